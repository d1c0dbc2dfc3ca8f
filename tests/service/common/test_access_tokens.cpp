// The token file: parsing, its errors naming the line, the hash a token is found by (and the tokens it is
// not), the lines `scalestain token add` writes and the file's mode.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sys/stat.h>

#include "pipeline/base/error.hpp"
#include "pipeline/base/sha256.hpp"
#include "service/common/access_tokens.hpp"
#include "temp_dir.hpp"
#include "error_code.hpp"

using namespace scalestain;

namespace {

std::string line_for(const std::string& name, const std::string& role, const std::string& token) {
    return name + " " + role + " sha256:" + to_hex(sha256(token));
}

void expect_invalid(const std::string& text, const std::string& needle) {
    {
        const test::ThrownError e = test::error_of([&] { parse_token_file(text, "tokens"); });
        EXPECT_EQ(e.code, ErrorCode::InvalidArgument);
        EXPECT_NE(e.message.find(needle), std::string::npos) << e.message;
    }
}

}  // namespace

TEST(AccessTokens, ParsesNamesRolesAndHashesSkippingCommentsAndBlankLines) {
    const std::string text = "# scalestaind tokens\n\n" + line_for("prometheus", "ops", "secret-ops") + "\n  " +
                             line_for("alice", "viewer", "secret-viewer") + "  \n" +
                             line_for("scanner-1", "ingest", "secret-ingest");
    const auto tokens = parse_token_file(text, "tokens");
    ASSERT_EQ(tokens.size(), 3u);
    EXPECT_EQ(tokens[0].name, "prometheus");
    EXPECT_EQ(tokens[0].role, AccessRole::Ops);
    EXPECT_EQ(tokens[1].name, "alice");
    EXPECT_EQ(tokens[1].role, AccessRole::Viewer);
    EXPECT_EQ(tokens[2].role, AccessRole::Ingest);
    EXPECT_EQ(tokens[1].hash, sha256("secret-viewer"));
}

TEST(AccessTokens, FindsATokenByItsHashOnly) {
    const auto tokens =
        parse_token_file(line_for("a", "ops", "token-a") + "\n" + line_for("b", "viewer", "token-b") + "\n", "tokens");
    const AccessToken* b = find_token(tokens, "token-b");
    ASSERT_NE(b, nullptr);
    EXPECT_EQ(b->name, "b");
    ASSERT_NE(find_token(tokens, "token-a"), nullptr);
    EXPECT_EQ(find_token(tokens, "token-a")->name, "a");
    EXPECT_EQ(find_token(tokens, "token-"), nullptr);
    EXPECT_EQ(find_token(tokens, "token-bb"), nullptr);
    EXPECT_EQ(find_token(tokens, ""), nullptr);
    // The stored text is a hash: presenting it is no token.
    EXPECT_EQ(find_token(tokens, to_hex(sha256("token-b"))), nullptr);
}

TEST(AccessTokens, RefusesMalformedLinesNamingThem) {
    expect_invalid("alice viewer\n", "tokens:1: expected NAME ROLE sha256:HEX");
    expect_invalid("\n" + line_for("alice", "admin", "t"), "tokens:2: unknown role 'admin'");
    expect_invalid("alice viewer sha256:abc\n", "tokens:1: expected sha256:");
    expect_invalid("alice viewer " + to_hex(sha256("t")) + "\n", "expected sha256:");
    expect_invalid("alice viewer sha256:" + std::string(64, 'G') + "\n", "expected sha256:");
    expect_invalid(line_for("alice", "viewer", "t") + " extra\n", "expected NAME ROLE");
    expect_invalid(line_for("al/ice", "viewer", "t"), "outside [A-Za-z0-9._-]");
    expect_invalid(line_for("alice", "viewer", "t") + "\n" + line_for("alice", "ops", "u"),
                   "tokens:2: token name 'alice' is given twice");
}

TEST(AccessTokens, CertificateLinesMapAWholeSubjectSpacesIncludedToANameAndRole) {
    const auto tokens = parse_token_file(line_for("alice-token", "viewer", "t") +
                                             "\nalice viewer subject:CN=alice,OU=Pathology,O=Example Hospital  \n"
                                             "scanner ingest   subject: CN=scanner-1,O=Example Hospital\n",
                                         "tokens");
    ASSERT_EQ(tokens.size(), 3u);
    EXPECT_EQ(tokens[1].subject, "CN=alice,OU=Pathology,O=Example Hospital");
    EXPECT_EQ(tokens[2].subject, "CN=scanner-1,O=Example Hospital");
    const AccessToken* alice = find_certificate(tokens, "CN=alice,OU=Pathology,O=Example Hospital");
    ASSERT_NE(alice, nullptr);
    EXPECT_EQ(alice->name, "alice");
    EXPECT_EQ(alice->role, AccessRole::Viewer);
    // Exact subjects only; a token line is no certificate, a certificate line no token.
    EXPECT_EQ(find_certificate(tokens, "CN=alice,OU=Pathology"), nullptr);
    EXPECT_EQ(find_certificate(tokens, "cn=alice,ou=pathology,o=example hospital"), nullptr);
    EXPECT_EQ(find_certificate(tokens, ""), nullptr);
    EXPECT_EQ(find_token(tokens, "CN=alice,OU=Pathology,O=Example Hospital"), nullptr);
    EXPECT_EQ(certificate_file_line("alice", AccessRole::Viewer, " CN=alice,O=X Y "),
              "alice viewer subject:CN=alice,O=X Y");
    EXPECT_THROW(certificate_file_line("alice", AccessRole::Viewer, "  "), Error);
}

TEST(AccessTokens, RefusesEmptyOrRepeatedSubjects) {
    expect_invalid("alice viewer subject:\n", "tokens:1: expected a certificate subject");
    expect_invalid("a viewer subject:CN=x\nb ops subject:CN=x\n", "tokens:2: subject 'CN=x' is given twice");
    expect_invalid("a viewer subject:CN=x\na ops subject:CN=y\n", "token name 'a' is given twice");
}

TEST(AccessTokens, GeneratedTokensAreLongRandomAndHashedInTheirLine) {
    const std::string a = generate_token(), b = generate_token();
    EXPECT_EQ(a.size(), 64u);
    EXPECT_EQ(a.find_first_not_of("0123456789abcdef"), std::string::npos);
    EXPECT_NE(a, b);
    const std::string line = token_file_line("alice", AccessRole::Viewer, a);
    EXPECT_EQ(line, "alice viewer sha256:" + to_hex(sha256(a)));
    EXPECT_EQ(line.find(a), std::string::npos);
    EXPECT_THROW(token_file_line("a b", AccessRole::Ops, a), Error);
}

TEST(AccessTokens, AppendsLinesToAFileOfMode0600) {
    const scalestain::test::TempDir dir;
    const std::string path = dir.path() + "/tokens";
    const std::string t1 = generate_token(), t2 = generate_token();
    append_token_line(path, token_file_line("one", AccessRole::Ops, t1));
    append_token_line(path, token_file_line("two", AccessRole::Ingest, t2));
    struct stat st {};
    ASSERT_EQ(::stat(path.c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0600u);
    const auto tokens = read_token_file(path);
    ASSERT_EQ(tokens.size(), 2u);
    ASSERT_NE(find_token(tokens, t2), nullptr);
    EXPECT_EQ(find_token(tokens, t2)->name, "two");
    EXPECT_EQ(find_token(tokens, t2)->role, AccessRole::Ingest);
}
