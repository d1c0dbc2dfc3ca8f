#include "dicom/net/transfer_syntax_plan.hpp"

#include <algorithm>
#include <cctype>
#include <map>

#include "dicom/core/transfer_syntax.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

const std::map<std::string, std::vector<std::string>>& named_syntaxes() {
    static const std::map<std::string, std::vector<std::string>> names{
        {"uncompressed", {std::string(kExplicitVrLittleEndianUid)}},
        {"explicit", {std::string(kExplicitVrLittleEndianUid)}},
        {"implicit", {std::string(kImplicitVrLittleEndianUid)}},
        {"rle", {"1.2.840.10008.1.2.5"}},
        {"jpeg", {"1.2.840.10008.1.2.4.50", "1.2.840.10008.1.2.4.51"}},
        {"jpegls", {"1.2.840.10008.1.2.4.80", "1.2.840.10008.1.2.4.81"}},
        {"j2k", {"1.2.840.10008.1.2.4.90", "1.2.840.10008.1.2.4.91"}},
    };
    return names;
}

bool is_uid(std::string_view text) {
    return !text.empty() && text.size() <= 64 && std::isdigit(static_cast<unsigned char>(text.front())) &&
           std::all_of(text.begin(), text.end(), [](char c) { return c == '.' || std::isdigit((unsigned char)c); });
}

bool is_uncompressed(std::string_view syntax) {
    return syntax == kExplicitVrLittleEndianUid || syntax == kImplicitVrLittleEndianUid;
}

}  // namespace

std::vector<std::string> transfer_syntaxes_from_names(const std::vector<std::string>& names) {
    std::vector<std::string> out;
    auto add = [&out](const std::string& uid) {
        if (std::find(out.begin(), out.end(), uid) == out.end()) out.push_back(uid);
    };
    for (const std::string& name : names) {
        if (is_uid(name)) {
            add(name);
            continue;
        }
        std::string lower = name;
        std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
        const auto found = named_syntaxes().find(lower);
        if (found == named_syntaxes().end()) {
            std::string known;
            for (const auto& [n, uids] : named_syntaxes()) known += (known.empty() ? "" : ", ") + n;
            throw Error(ErrorCode::InvalidArgument,
                        "unknown transfer syntax '" + name + "' (a UID or one of: " + known + ")");
        }
        for (const std::string& uid : found->second) add(uid);
    }
    return out;
}

bool decodable_to_uncompressed(std::string_view stored) noexcept {
    // What the instance transcoder decodes (dicom/read/instance_transcoder.hpp): the slide reader's syntaxes.
    return transfer_syntax_kind(stored) != PixelEncoding::Unsupported;
}

std::vector<std::string> syntaxes_to_propose(std::string_view stored, const std::vector<std::string>& preference) {
    const bool decodable = decodable_to_uncompressed(stored);
    auto sendable = [&](std::string_view syntax) { return syntax == stored || (decodable && is_uncompressed(syntax)); };
    std::vector<std::string> out;
    auto add = [&out](std::string_view uid) {
        if (std::find(out.begin(), out.end(), uid) == out.end()) out.emplace_back(uid);
    };
    if (preference.empty()) {
        add(stored);
        if (decodable) {
            add(kExplicitVrLittleEndianUid);
            add(kImplicitVrLittleEndianUid);
        }
        return out;
    }
    for (const std::string& syntax : preference)
        if (sendable(syntax)) add(syntax);
    return out;
}

}  // namespace scalestain
