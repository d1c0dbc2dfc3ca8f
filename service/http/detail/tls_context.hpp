// The HTTPS port's OpenSSL side: the server context built from TlsSettings (certificate, key, trusted CAs,
// BCP 195 profile), the subject of a verified client certificate, and why a handshake failed.
//
// Profiles (PS3.15 Annex B.9-B.11, BCP 195 = RFC 7525), as OpenSSL cipher lists. Every profile refuses
// SSLv3, TLS 1.0 and 1.1 (TLS 1.2 is the minimum) and compression:
//   bcp195     TLS 1.2: ECDHE-RSA-AES128-GCM-SHA256, ECDHE-RSA-AES256-GCM-SHA384, DHE-RSA-AES128-GCM-SHA256,
//              DHE-RSA-AES256-GCM-SHA384 (RFC 7525 4.2), then AES128-SHA (TLS_RSA_WITH_AES_128_CBC_SHA, the
//              retired AES profile's suite, B.9's fallback for older clients); TLS 1.3: OpenSSL's defaults.
//   bcp195-nd  TLS 1.2: the four RFC 7525 suites only (B.10, non-downgrading); TLS 1.3: OpenSSL's defaults.
//   bcp195-ex  TLS 1.2: ECDHE with AES-GCM only, RSA and ECDSA certificates (B.11); TLS 1.3: the AES-GCM
//              suites only.
// The server's order of preference wins; DHE uses OpenSSL's built-in groups sized to the certificate.
#pragma once

#include <boost/asio/ssl/context.hpp>
#include <boost/system/error_code.hpp>
#include <memory>
#include <string>
#include <string_view>

#include "pipeline/base/tls_settings.hpp"

namespace scalestain {

// The TLS 1.2 cipher list and the TLS 1.3 cipher suites of `profile` in OpenSSL's syntax.
std::string_view tls12_cipher_list(TlsProfile profile) noexcept;
std::string_view tls13_ciphersuites(TlsProfile profile) noexcept;

// The server context of `settings` (enabled()). Client certificates are asked for when
// trusted_certificates is set and required with require_client_certificate; an unverifiable one fails the
// handshake. An encrypted private key is refused rather than prompted for. Throws Error(Io) naming the file
// that cannot be loaded (and OpenSSL's reason), Error(InvalidArgument) when the key does not match the
// certificate.
std::unique_ptr<boost::asio::ssl::context> make_https_context(const TlsSettings& settings);

// The subject of the client certificate that `ssl`'s handshake verified, in RFC 4514 form
// ("CN=alice,OU=Pathology,O=Example Hospital", as `openssl x509 -noout -subject -nameopt RFC2253` prints it);
// empty when the client sent none.
std::string verified_client_subject(SSL* ssl);

// The label of scalestain_http_tls_failures_total for a failed server handshake on `ssl`:
// "handshake_timeout", "client_certificate" (none sent though required, or not verifiable against the
// trusted CAs) or "handshake_failed" (anything else: no shared protocol or cipher, garbage).
std::string_view handshake_failure_reason(const boost::system::error_code& ec, SSL* ssl);

}  // namespace scalestain
