// `scalestain token add`: a new HTTP bearer token for scalestaind's http.tokens_file. The token is printed
// once, on stdout; the file gets only its SHA-256 (service/common/access_tokens.hpp), so whoever reads the
// file cannot use it. With --subject the line names a client certificate instead, and nothing is printed.
#include <cstdio>

#include "pipeline/base/error.hpp"
#include "service/cli/command_line.hpp"
#include "service/cli/commands.hpp"
#include "service/common/access_tokens.hpp"

namespace scalestain::cli {

int run_token(const Args& args) {
    const CommandLine cl(args, OptionSpec{{"file", "name", "role", "subject"}, {}});
    if (cl.help() || cl.positionals().empty()) {
        std::puts(
            "usage: scalestain token add --file TOKENS_FILE --name NAME --role ops|viewer|ingest [--subject DN]\n\n"
            "Generates a random bearer token (32 bytes from the system's secure generator), prints it once\n"
            "and appends 'NAME ROLE sha256:HEX' to TOKENS_FILE (created with mode 0600), the file\n"
            "scalestaind's http.tokens_file names; restart the daemon to load it. Roles: ops (/metrics, the\n"
            "job API), viewer (DICOMweb reads), ingest (DICOMweb STOW-RS). A name may appear once; to revoke\n"
            "a token, delete its line.\n\n"
            "--subject DN adds a client certificate instead of a token: 'NAME ROLE subject:DN', where DN is the\n"
            "certificate's subject as `openssl x509 -noout -subject -nameopt RFC2253` prints it\n"
            "(e.g. 'CN=scanner-1,OU=Pathology,O=Example Hospital'). Over HTTPS with http.tls.trusted_certificates,\n"
            "a client presenting a certificate of that subject, verified against those CAs, is NAME.");
        return cl.help() ? 0 : 2;
    }
    cl.expect_positionals(1, "scalestain token add --file F --name N --role R");
    if (cl.positionals()[0] != "add")
        throw Error(ErrorCode::InvalidArgument, "unknown token command '" + cl.positionals()[0] + "' (add)");
    const std::string path = cl.required("file");
    const std::string name = cl.required("name");
    const AccessRole role = access_role_from_string(cl.required("role"));
    try {
        for (const AccessToken& t : read_token_file(path))
            if (t.name == name) throw Error(ErrorCode::InvalidArgument, "name '" + name + "' is already in " + path);
    } catch (const Error& e) {
        if (e.code() != ErrorCode::NotFound) throw;  // a missing file is created
    }
    if (const auto subject = cl.value("subject")) {
        append_token_line(path, certificate_file_line(name, role, *subject));
        std::fprintf(stderr, "certificate '%s' (role %s) added to %s\n", name.c_str(),
                     std::string(to_string(role)).c_str(), path.c_str());
        return 0;
    }
    const std::string token = generate_token();
    append_token_line(path, token_file_line(name, role, token));
    std::printf("%s\n", token.c_str());
    std::fprintf(stderr, "token '%s' (role %s) added to %s; it is shown only now\n", name.c_str(),
                 std::string(to_string(role)).c_str(), path.c_str());
    return 0;
}

}  // namespace scalestain::cli
