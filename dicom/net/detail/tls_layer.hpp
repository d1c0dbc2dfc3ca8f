// DCMTK's TLS layer (dcmtls over OpenSSL) set up from TlsSettings: the DICOM server's secure transport and
// the store SCU's (PS3.15 Annex B secure transport connection profiles, BCP 195).
#pragma once

#include <memory>
#include <string>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmtls/tlslayer.h>
#include <dcmtk/ofstd/ofcond.h>

#include "pipeline/base/tls_settings.hpp"

namespace scalestain {

enum class TlsRole { Server, Client };

// A layer restricted to settings.profile's protocol versions and cipher suites that presents
// settings.certificate (a server must have one, a client may) and verifies peers against
// settings.trusted_certificates (a PEM file, or a folder of c_rehash'ed ones). A client always requires
// a trusted server certificate; a server requires a client certificate with require_client_certificate,
// else verifies one a client presents (and asks for none without trusted_certificates).
// `config_key` is the configuration table the settings come from ("dicom.tls", "destinations.pacs"):
// errors name it, the setting and the file. Throws Error(InvalidArgument) for a missing or unreadable
// file, one that holds no certificate or key, a key that is not the certificate's, a client without
// trusted certificates, or a server without a certificate.
std::unique_ptr<DcmTLSTransportLayer> make_tls_layer(const TlsSettings& settings, TlsRole role,
                                                     const std::string& config_key);

// Whether a condition of DCMTK's network came from its TLS layer (a failed handshake or TLS record).
bool is_tls_condition(const OFCondition& cond);

}  // namespace scalestain
