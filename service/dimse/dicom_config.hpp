// The daemon's DICOM listener settings (the [dicom] table of the configuration).
#pragma once

#include <string>
#include <vector>

#include "pipeline/base/tls_settings.hpp"

namespace scalestain {

struct DicomConfig {
    std::string ae_title = "SCALESTAIN";
    std::string bind = "0.0.0.0";  // IPv4 address listened on; 0.0.0.0: every interface
    int port = 11112;              // 0: an ephemeral port (tests)
    int max_associations = 8;
    std::vector<std::string> allowed_calling_aes;  // empty: any calling AE title is accepted
    int timeout_seconds = 30;                      // ACSE and DIMSE timeouts
    int association_timeout_seconds = 30;          // from a connection to its whole A-ASSOCIATE-RQ
    // [dicom.tls]: with a certificate the port speaks DICOM TLS only (PS3.15 B.9-B.11), never plain.
    TlsSettings tls;

    bool operator==(const DicomConfig&) const = default;
};

}  // namespace scalestain
