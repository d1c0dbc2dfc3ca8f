#include "dicom/net/detail/tls_layer.hpp"

#include <openssl/ssl.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>

#include <dcmtk/dcmdata/dcerror.h>
#include <dcmtk/dcmtls/tlsciphr.h>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

DcmTLSSecurityProfile dcmtk_profile(TlsProfile profile) {
    switch (profile) {
        case TlsProfile::Bcp195:
            return TSP_Profile_BCP195;
        case TlsProfile::Bcp195NonDowngrading:
            return TSP_Profile_BCP195_ND;
        case TlsProfile::Bcp195Extended:
            return TSP_Profile_BCP195_Extended;
    }
    return TSP_Profile_BCP195;
}

// Names one setting and its file in errors: dicom.tls.private_key "/etc/scalestain/key.pem".
struct Setting {
    const std::string& config_key;
    const char* name;
    const std::string& path;

    std::string text() const { return config_key + "." + name + " \"" + path + "\""; }
    [[noreturn]] void fail(const std::string& why) const {
        throw Error(ErrorCode::InvalidArgument, text() + ": " + why);
    }
    // Fails unless `path` is a regular file this process can read.
    void check_readable() const {
        std::error_code ec;
        if (!fs::exists(path, ec)) fail("does not exist");
        if (!fs::is_regular_file(path, ec)) fail("is not a file");
        std::FILE* f = std::fopen(path.c_str(), "rb");
        if (f == nullptr) fail(std::string("cannot be read: ") + std::strerror(errno));
        std::fclose(f);
    }
};

// A folder of trusted certificates is searched by subject hash (OpenSSL's hash_dir lookup): without the
// NAME.0 links of `openssl rehash` (c_rehash) nothing in it would ever be found and every peer refused.
bool holds_hashed_certificates(const std::string& folder) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(folder, ec)) {
        const std::string name = entry.path().filename().string();
        const auto dot = name.rfind('.');
        if (dot == 8 && name.size() > 9 && name.find_first_not_of("0123456789abcdef") == dot &&
            name.find_first_not_of("0123456789", dot + 1) == std::string::npos)
            return true;
    }
    return false;
}

// OpenSSL would ask on the terminal for the passphrase of an encrypted key; a daemon has none, so such a
// key fails to load at once and the error says why.
int no_passphrase(char*, int, int, void*) { return 0; }

}  // namespace

std::unique_ptr<DcmTLSTransportLayer> make_tls_layer(const TlsSettings& settings, TlsRole role,
                                                     const std::string& config_key) {
    static std::once_flag openssl_initialized;
    std::call_once(openssl_initialized, [] { DcmTLSTransportLayer::initializeOpenSSL(); });

    const Setting certificate{config_key, "certificate", settings.certificate};
    const Setting private_key{config_key, "private_key", settings.private_key};
    const Setting trusted{config_key, "trusted_certificates", settings.trusted_certificates};
    if (role == TlsRole::Server && settings.certificate.empty())
        throw Error(ErrorCode::InvalidArgument, config_key + ".certificate: missing (a TLS server needs one)");
    if (role == TlsRole::Client && settings.trusted_certificates.empty())
        throw Error(ErrorCode::InvalidArgument,
                    config_key + ".trusted_certificates: missing (the peer's certificate is verified against them)");

    auto layer = std::make_unique<DcmTLSTransportLayer>(role == TlsRole::Server ? NET_ACCEPTOR : NET_REQUESTOR, nullptr,
                                                        OFFalse);
    if (!*layer) throw Error(ErrorCode::Internal, config_key + ": OpenSSL could not create a TLS context");
    SSL_CTX_set_default_passwd_cb(layer->getNativeHandle(), no_passphrase);

    if (!settings.certificate.empty()) {
        certificate.check_readable();
        private_key.check_readable();
        // The key first: OpenSSL refuses a key that does not fit a certificate already loaded with a vague
        // message, while a certificate loaded second replaces the key, which the check below then names.
        const OFCondition key = layer->setPrivateKeyFile(settings.private_key.c_str(), DCF_Filetype_PEM);
        if (key.bad()) private_key.fail(std::string("holds no unencrypted PEM private key (") + key.text() + ")");
        if (layer->setCertificateFile(settings.certificate.c_str(), DCF_Filetype_PEM).bad())
            certificate.fail("holds no PEM certificate");
        if (!layer->checkPrivateKeyMatchesCertificate()) private_key.fail("is not the key of " + certificate.text());
    }

    DcmCertificateVerification verification = DCV_requireCertificate;
    if (!settings.trusted_certificates.empty()) {
        std::error_code ec;
        OFCondition added;
        if (fs::is_directory(settings.trusted_certificates, ec)) {
            if (!holds_hashed_certificates(settings.trusted_certificates))
                trusted.fail("holds no certificate links by subject hash (run `openssl rehash` on the folder)");
            added = layer->addTrustedCertificateDir(settings.trusted_certificates.c_str(), DCF_Filetype_PEM);
        } else {
            trusted.check_readable();
            added = layer->addTrustedCertificateFile(settings.trusted_certificates.c_str(), DCF_Filetype_PEM);
        }
        if (added.bad()) trusted.fail(std::string("holds no PEM certificate (") + added.text() + ")");
        if (role == TlsRole::Server && !settings.require_client_certificate) verification = DCV_checkCertificate;
    } else {
        // A server without trusted certificates could verify no client certificate: it asks for none.
        verification = DCV_ignoreCertificate;
    }

    const OFCondition profile = layer->setTLSProfile(dcmtk_profile(settings.profile));
    if (profile.bad())
        throw Error(ErrorCode::Internal,
                    config_key + ".profile: " + std::string(to_string(settings.profile)) + ": " + profile.text());
    const OFCondition suites = layer->activateCipherSuites();
    if (suites.bad())
        throw Error(ErrorCode::Internal, config_key + ".profile: OpenSSL refused the cipher suites of " +
                                             std::string(to_string(settings.profile)) + ": " + suites.text());
    // B.9 would let a peer fall back to TLS 1.0 or 1.1; this node never goes below TLS 1.2 (the later two
    // profiles set the same minimum).
    if (SSL_CTX_set_min_proto_version(layer->getNativeHandle(), TLS1_2_VERSION) != 1)
        throw Error(ErrorCode::Internal, config_key + ": OpenSSL refused TLS 1.2 as the lowest version");
    layer->setCertificateVerification(verification);
    return layer;
}

bool is_tls_condition(const OFCondition& cond) { return cond.bad() && cond.module() == OFM_dcmtls; }

}  // namespace scalestain
