// TLS settings shared by the DICOM listener and its store SCU (PS3.15 Annex B secure transport) and the
// HTTPS server: which certificate proves who we are, which certificates we trust, which protocol profile.
// A plain value: the DICOM adapter maps it onto DCMTK's TLS layer, the HTTP server onto OpenSSL directly.
#pragma once

#include <string>
#include <string_view>

namespace scalestain {

// The BCP 195 profiles of PS3.15 Annex B.9-B.11 (TLS 1.2 or later, the RFC 7525 cipher suites).
enum class TlsProfile {
    Bcp195,                // B.9: BCP 195, TLS 1.2 and 1.3 (interoperates with older peers)
    Bcp195NonDowngrading,  // B.10: BCP 195 without the fallback cipher suites (DCMTK's tools' default)
    Bcp195Extended,        // B.11: TLS 1.2 with only the ECDHE/DHE AES-GCM suites
};

std::string_view to_string(TlsProfile profile);  // "bcp195", "bcp195-nd", "bcp195-ex"
// Throws Error(InvalidArgument) naming the accepted names.
TlsProfile tls_profile_from_string(std::string_view name);

struct TlsSettings {
    std::string certificate;           // PEM certificate (chain) presented to peers; empty: TLS off
    std::string private_key;           // PEM private key of `certificate`
    std::string trusted_certificates;  // PEM CA file, or a folder of them (c_rehash'ed); verifies peers
    TlsProfile profile = TlsProfile::Bcp195;
    // Server side: a peer without a certificate signed by `trusted_certificates` is refused.
    bool require_client_certificate = false;

    bool enabled() const { return !certificate.empty(); }
    bool operator==(const TlsSettings&) const = default;
};

}  // namespace scalestain
