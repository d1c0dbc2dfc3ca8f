#include "service/http/detail/tls_context.hpp"

#include <boost/asio/ssl/error.hpp>
#include <boost/beast/core/error.hpp>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <unistd.h>
#include <openssl/err.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>

#include "pipeline/base/error.hpp"

namespace scalestain {

namespace {

constexpr std::string_view kRfc7525 =
    "ECDHE-RSA-AES128-GCM-SHA256:ECDHE-RSA-AES256-GCM-SHA384:DHE-RSA-AES128-GCM-SHA256:DHE-RSA-AES256-GCM-SHA384";

// OpenSSL's queued reasons (the last is the most specific), emptied so that the next call starts clean.
std::string openssl_errors() {
    std::string out;
    while (const unsigned long e = ERR_get_error()) {
        char text[256];
        ERR_error_string_n(e, text, sizeof text);
        out = text;
    }
    return out.empty() ? "unknown OpenSSL error" : out;
}

[[noreturn]] void fail_file(std::string_view what, const std::string& path) {
    throw Error(ErrorCode::Io, "cannot load the HTTPS " + std::string(what) + " " + path + ": " + openssl_errors());
}

// OpenSSL reports a missing or unreadable file as "system lib": the system's reason is clearer.
void require_readable(std::string_view what, const std::string& path) {
    if (::access(path.c_str(), R_OK) != 0)
        throw Error(ErrorCode::Io,
                    "cannot load the HTTPS " + std::string(what) + " " + path + ": " + std::strerror(errno));
}

// Refuses to ask for a passphrase: the daemon has no terminal, and OpenSSL's default would read one.
int no_passphrase(char*, int, int, void*) { return 0; }

}  // namespace

std::string_view tls12_cipher_list(TlsProfile profile) noexcept {
    switch (profile) {
        case TlsProfile::Bcp195:
            return "ECDHE-RSA-AES128-GCM-SHA256:ECDHE-RSA-AES256-GCM-SHA384:DHE-RSA-AES128-GCM-SHA256:"
                   "DHE-RSA-AES256-GCM-SHA384:AES128-SHA";
        case TlsProfile::Bcp195NonDowngrading:
            return kRfc7525;
        case TlsProfile::Bcp195Extended:
            return "ECDHE-ECDSA-AES128-GCM-SHA256:ECDHE-RSA-AES128-GCM-SHA256:ECDHE-ECDSA-AES256-GCM-SHA384:"
                   "ECDHE-RSA-AES256-GCM-SHA384";
    }
    return kRfc7525;
}

std::string_view tls13_ciphersuites(TlsProfile profile) noexcept {
    if (profile == TlsProfile::Bcp195Extended) return "TLS_AES_256_GCM_SHA384:TLS_AES_128_GCM_SHA256";
    return "TLS_AES_256_GCM_SHA384:TLS_CHACHA20_POLY1305_SHA256:TLS_AES_128_GCM_SHA256";
}

std::unique_ptr<boost::asio::ssl::context> make_https_context(const TlsSettings& settings) {
    namespace ssl = boost::asio::ssl;
    ERR_clear_error();
    auto context = std::make_unique<ssl::context>(ssl::context::tls_server);
    SSL_CTX* ctx = context->native_handle();
    context->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 | ssl::context::no_sslv3 |
                         ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 | ssl::context::no_compression |
                         ssl::context::single_dh_use);
    if (SSL_CTX_set_min_proto_version(ctx, TLS1_2_VERSION) != 1 ||
        SSL_CTX_set_cipher_list(ctx, std::string(tls12_cipher_list(settings.profile)).c_str()) != 1 ||
        SSL_CTX_set_ciphersuites(ctx, std::string(tls13_ciphersuites(settings.profile)).c_str()) != 1)
        throw Error(ErrorCode::Internal, "OpenSSL refuses the HTTPS profile " +
                                             std::string(to_string(settings.profile)) + ": " + openssl_errors());
    SSL_CTX_set_options(ctx, SSL_OP_CIPHER_SERVER_PREFERENCE);
    SSL_CTX_set_dh_auto(ctx, 1);
    SSL_CTX_set_default_passwd_cb(ctx, &no_passphrase);

    require_readable("certificate", settings.certificate);
    require_readable("private key", settings.private_key);
    if (SSL_CTX_use_certificate_chain_file(ctx, settings.certificate.c_str()) != 1)
        fail_file("certificate", settings.certificate);
    if (SSL_CTX_use_PrivateKey_file(ctx, settings.private_key.c_str(), SSL_FILETYPE_PEM) != 1)
        fail_file("private key", settings.private_key);
    if (SSL_CTX_check_private_key(ctx) != 1)
        throw Error(ErrorCode::InvalidArgument, "the HTTPS private key " + settings.private_key +
                                                    " does not belong to the certificate " + settings.certificate);

    if (!settings.trusted_certificates.empty()) {
        const std::string& trusted = settings.trusted_certificates;
        std::error_code ec;
        const bool folder = std::filesystem::is_directory(trusted, ec);
        if (!folder && !std::filesystem::is_regular_file(trusted, ec)) {
            throw Error(ErrorCode::Io,
                        "cannot load the HTTPS trusted certificates " + trusted + ": no such file or folder");
        }
        if (SSL_CTX_load_verify_locations(ctx, folder ? nullptr : trusted.c_str(),
                                          folder ? trusted.c_str() : nullptr) != 1)
            fail_file("trusted certificates", trusted);
        // A CA file's subjects go into the CertificateRequest, so that clients holding several certificates
        // pick the right one; a hashed folder is read lazily and names none.
        if (!folder) {
            if (STACK_OF(X509_NAME)* names = SSL_load_client_CA_file(trusted.c_str()))
                SSL_CTX_set_client_CA_list(ctx, names);
            ERR_clear_error();
        }
        SSL_CTX_set_verify(
            ctx, SSL_VERIFY_PEER | (settings.require_client_certificate ? SSL_VERIFY_FAIL_IF_NO_PEER_CERT : 0),
            nullptr);
        // Session resumption with client verification needs an id context (OpenSSL refuses it otherwise).
        static constexpr unsigned char kSessionContext[] = "scalestaind-https";
        SSL_CTX_set_session_id_context(ctx, kSessionContext, sizeof kSessionContext - 1);
    }
    return context;
}

std::string verified_client_subject(SSL* ssl) {
    X509* cert = SSL_get1_peer_certificate(ssl);
    if (!cert) return {};
    std::string subject;
    if (SSL_get_verify_result(ssl) == X509_V_OK) {
        if (BIO* bio = BIO_new(BIO_s_mem())) {
            if (X509_NAME_print_ex(bio, X509_get_subject_name(cert), 0, XN_FLAG_RFC2253) >= 0) {
                char* data = nullptr;
                const long size = BIO_get_mem_data(bio, &data);
                if (data && size > 0) subject.assign(data, std::size_t(size));
            }
            BIO_free(bio);
        }
    }
    X509_free(cert);
    return subject;
}

std::string_view handshake_failure_reason(const boost::system::error_code& ec, SSL* ssl) {
    if (ec == boost::beast::error::timeout) return "handshake_timeout";
    if (ssl && SSL_get_verify_result(ssl) != X509_V_OK) return "client_certificate";
    if (ec.category() == boost::asio::error::get_ssl_category() &&
        ERR_GET_REASON(static_cast<unsigned long>(ec.value())) == SSL_R_PEER_DID_NOT_RETURN_A_CERTIFICATE)
        return "client_certificate";
    return "handshake_failed";
}

}  // namespace scalestain
