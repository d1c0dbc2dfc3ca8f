// What a WADO-RS retrieve of study, series or instance resources sends (PS3.18 10.4.1, 8.7.3): each
// instance as a part of multipart/related; type="application/dicom", in the transfer syntax chosen from the
// Accept header and the syntax the instance is stored in.
#pragma once

#include <functional>
#include <optional>
#include <string>

namespace scalestain::dicomweb {

inline constexpr const char* kDicomMediaType = "application/dicom";

// Whether this server can send an instance stored in its first syntax in the second (transcoded).
using CanTranscode = std::function<bool(const std::string& stored_ts, const std::string& wanted_ts)>;

// The transfer syntax an instance stored in `stored_ts` is sent in: the first Accept range (highest q first)
// that is multipart/related with type application/dicom (or no type), or */*, and whose transfer-syntax
// is "*" or the stored syntax (the stored bytes), or one `can_transcode` makes. A range naming no syntax
// asks for Explicit VR Little Endian, the default of application/dicom (PS3.18 Table 8.7.3-2). An empty
// Accept is */*. nullopt when no range can be satisfied (406).
std::optional<std::string> choose_instance_syntax(const std::string& accept, const std::string& stored_ts,
                                                  const CanTranscode& can_transcode);

}  // namespace scalestain::dicomweb
