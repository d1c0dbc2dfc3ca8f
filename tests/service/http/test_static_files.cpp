// The viewer's files served from a folder: index at PREFIX/, files by name with their Content-Type, a
// redirect from PREFIX, revalidation by ETag, no way to name anything outside the folder, no symbolic link
// followed, and no server path in any answer.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "service/http/http_server.hpp"
#include "service/http/static_files.hpp"
#include "http_request_support.hpp"
#include "temp_dir.hpp"

namespace scalestain {
namespace {

HttpResponse get(const HttpRouter& router, const std::string& target, const std::string& etag = "") {
    HttpRequest r = test::make_request("GET", target);
    if (!etag.empty()) r.headers["if-none-match"] = etag;
    return router.dispatch(r);
}

class StaticFilesTest : public ::testing::Test {
protected:
    StaticFilesTest() {
        std::filesystem::create_directory(dir.file("dist"));
        std::ofstream(dir.file("dist/index.html")) << "<!doctype html><title>viewer</title>";
        std::ofstream(dir.file("dist/viewer.js")) << "console.log(1)";
        std::ofstream(dir.file("dist/decode.wasm"), std::ios::binary) << std::string("\0asm\1\0\0\0", 8);
        std::ofstream(dir.file("dist/.hidden")) << "secret";
        std::ofstream(dir.file("outside.txt")) << "outside";
        add_static_routes(router, "/viewer", dir.file("dist"));
    }
    test::TempDir dir;
    HttpRouter router;
};

TEST_F(StaticFilesTest, IndexAndFilesWithTheirTypes) {
    const HttpResponse index = get(router, "/viewer/?study=1.2.3");
    EXPECT_EQ(index.status, 200);
    EXPECT_EQ(index.body, "<!doctype html><title>viewer</title>");
    EXPECT_EQ(index.content_type, "text/html; charset=utf-8");
    const HttpResponse js = get(router, "/viewer/viewer.js");
    EXPECT_EQ(js.status, 200);
    EXPECT_EQ(js.body, "console.log(1)");
    EXPECT_EQ(js.content_type, "text/javascript; charset=utf-8");
    const HttpResponse wasm = get(router, "/viewer/decode.wasm");
    EXPECT_EQ(wasm.status, 200);
    EXPECT_EQ(wasm.content_type, "application/wasm");  // browsers compile streamed wasm only with this type
    EXPECT_EQ(wasm.body.size(), 8u);
}

TEST_F(StaticFilesTest, PrefixRedirectsKeepingTheQuery) {
    const HttpResponse r = get(router, "/viewer?study=1.2.3&blend=0.5");
    EXPECT_EQ(r.status, 301);
    EXPECT_EQ(r.headers.at("Location"), "/viewer/?study=1.2.3&blend=0.5");
}

TEST_F(StaticFilesTest, RevalidatesByETag) {
    const HttpResponse first = get(router, "/viewer/viewer.js");
    ASSERT_EQ(first.status, 200);
    const std::string etag = first.headers.at("ETag");
    EXPECT_EQ(first.headers.at("Cache-Control"), "no-cache");
    const HttpResponse again = get(router, "/viewer/viewer.js", etag);
    EXPECT_EQ(again.status, 304);
    EXPECT_TRUE(again.body.empty());
    EXPECT_EQ(get(router, "/viewer/viewer.js", "\"other\"").status, 200);
}

TEST_F(StaticFilesTest, NothingOutsideTheFolderNorHidden) {
    EXPECT_EQ(get(router, "/viewer/..").status, 404);
    EXPECT_EQ(get(router, "/viewer/.hidden").status, 404);
    EXPECT_EQ(get(router, "/viewer/..%2Foutside.txt").status, 404);
    EXPECT_EQ(get(router, "/viewer/missing.js").status, 404);
    EXPECT_EQ(get(router, "/viewer/../outside.txt").status, 404);
}

TEST_F(StaticFilesTest, NoAnswerNamesAServerPath) {
    for (const std::string target : {"/viewer/missing.js", "/viewer/.hidden", "/viewer/..%2Foutside.txt"}) {
        const HttpResponse r = get(router, target);
        EXPECT_EQ(r.status, 404);
        EXPECT_EQ(r.body.find(dir.path()), std::string::npos) << r.body;
    }
    // Not bundled yet: the folder is missing, and still not named.
    HttpRouter elsewhere;
    add_static_routes(elsewhere, "/viewer", dir.file("not-bundled"));
    const HttpResponse r = get(elsewhere, "/viewer/");
    EXPECT_EQ(r.status, 404);
    EXPECT_EQ(r.body.find(dir.path()), std::string::npos) << r.body;
    EXPECT_NE(r.body.find("not installed"), std::string::npos) << r.body;
}

// A symbolic link in the folder is not followed, wherever it points: out of the folder (to a file or a
// folder) or to a file inside it.
TEST_F(StaticFilesTest, SymbolicLinksAreNotFollowed) {
    std::filesystem::create_symlink(dir.file("outside.txt"), dir.file("dist/out.txt"));
    std::filesystem::create_symlink("/etc/passwd", dir.file("dist/passwd.txt"));
    std::filesystem::create_symlink("viewer.js", dir.file("dist/alias.js"));
    std::filesystem::create_directory_symlink(dir.path(), dir.file("dist/up"));
    for (const std::string target : {"/viewer/out.txt", "/viewer/passwd.txt", "/viewer/alias.js", "/viewer/up"}) {
        const HttpResponse r = get(router, target);
        EXPECT_EQ(r.status, 404) << target;
        EXPECT_EQ(r.body.find("outside"), std::string::npos) << target << ": " << r.body;
        EXPECT_EQ(r.body.find("root:"), std::string::npos) << target << ": " << r.body;
    }
    // Nor is anything but a regular file served (a FIFO would block the open for a writer).
    ASSERT_EQ(::mkfifo(dir.file("dist/pipe.js").c_str(), 0600), 0);
    EXPECT_EQ(get(router, "/viewer/pipe.js").status, 404);
    EXPECT_EQ(get(router, "/viewer/viewer.js").status, 200);
}

// The folder itself may be a link (an install that points the configured path at the current bundle).
TEST_F(StaticFilesTest, TheFolderItselfMayBeALink) {
    std::filesystem::create_directory_symlink(dir.file("dist"), dir.file("current"));
    HttpRouter linked;
    add_static_routes(linked, "/viewer", dir.file("current"));
    const HttpResponse r = get(linked, "/viewer/viewer.js");
    EXPECT_EQ(r.status, 200);
    EXPECT_EQ(r.body, "console.log(1)");
}

TEST(ContentTypeOf, ByExtension) {
    EXPECT_EQ(content_type_of("a.css"), "text/css; charset=utf-8");
    EXPECT_EQ(content_type_of("a.js.map"), "application/json");
    EXPECT_EQ(content_type_of("README"), "application/octet-stream");
}

}  // namespace
}  // namespace scalestain
