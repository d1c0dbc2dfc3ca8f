// A DICOM peer the daemon sends derived series to (destinations.NAME), also a C-MOVE destination.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "pipeline/base/tls_settings.hpp"

namespace scalestain {

struct Destination {
    std::string ae_title;
    std::string host;
    int port = 104;
    // Transfer syntax UIDs to propose, most wanted first; empty: each file's own, then the uncompressed
    // ones (dicom/net/transfer_syntax_plan.hpp).
    std::vector<std::string> transfer_syntaxes;
    // tls = true: DICOM TLS to this peer (dicom/net/store_scu.hpp), its keys defaulting to [dicom.tls]'s;
    // require_client_certificate does not apply. nullopt: plain DICOM.
    std::optional<TlsSettings> tls;

    bool operator==(const Destination&) const = default;
};

// The configuration table of destination `name`, for errors about its settings: "destinations.NAME".
inline std::string destination_config_key(const std::string& name) { return "destinations." + name; }

}  // namespace scalestain
