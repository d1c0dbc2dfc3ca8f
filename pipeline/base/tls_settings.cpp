#include "pipeline/base/tls_settings.hpp"

#include "pipeline/base/error.hpp"

namespace scalestain {

namespace {

struct ProfileName {
    TlsProfile profile;
    std::string_view name;
};

constexpr ProfileName kProfiles[] = {
    {TlsProfile::Bcp195, "bcp195"},
    {TlsProfile::Bcp195NonDowngrading, "bcp195-nd"},
    {TlsProfile::Bcp195Extended, "bcp195-ex"},
};

}  // namespace

std::string_view to_string(TlsProfile profile) {
    for (const auto& p : kProfiles)
        if (p.profile == profile) return p.name;
    return "bcp195";
}

TlsProfile tls_profile_from_string(std::string_view name) {
    std::string known;
    for (const auto& p : kProfiles) {
        if (p.name == name) return p.profile;
        known += (known.empty() ? "" : ", ") + std::string(p.name);
    }
    throw Error(ErrorCode::InvalidArgument, "unknown TLS profile \"" + std::string(name) + "\" (known: " + known + ")");
}

}  // namespace scalestain
