#include "service/dicomweb/detail/instance_negotiation.hpp"

#include "service/common/header_text.hpp"
#include "service/dicomweb/detail/web_common.hpp"
#include "service/dicomweb/multipart.hpp"

namespace scalestain::dicomweb {

std::optional<std::string> choose_instance_syntax(const std::string& accept, const std::string& stored_ts,
                                                  const CanTranscode& can_transcode) {
    for (const MediaType& range : parse_accept(accept)) {
        if (range.q <= 0) continue;
        if (range.type == "multipart/related") {
            const std::string type = ascii_lower(range.param("type"));
            if (!type.empty() && type != kDicomMediaType) continue;
        } else if (range.type != "*/*") {
            // A single application/dicom body (or a zip) is not offered: every answer is multipart.
            continue;
        }
        const std::string ts = range.param("transfer-syntax");
        const std::string wanted = ts.empty() ? std::string(kExplicitLittle) : ts;
        if (wanted == "*" || wanted == stored_ts) return stored_ts;
        if (can_transcode && can_transcode(stored_ts, wanted)) return wanted;
    }
    return std::nullopt;
}

}  // namespace scalestain::dicomweb
