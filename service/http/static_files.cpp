#include "service/http/static_files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>

#include "pipeline/base/scoped_fd.hpp"

namespace scalestain {
namespace {

bool is_safe_name(const std::string& name) {
    if (name.empty() || name.front() == '.' || name.size() > 255) return false;
    return std::all_of(name.begin(), name.end(),
                       [](unsigned char c) { return std::isalnum(c) != 0 || c == '.' || c == '_' || c == '-'; });
}

// Responses name the file asked for, never where the folder is on the server.
HttpResponse not_found(const std::string& name) { return HttpResponse::text(404, "no such file: " + name + "\n"); }

HttpResponse serve_file(const HttpRequest& request, const std::string& folder, const std::string& name) {
    if (!is_safe_name(name)) return not_found(name);
    // The folder as configured (it may itself be a link, set by the operator); the file then relative to it,
    // never through a symbolic link (O_NOFOLLOW), even one that stays inside: the bundle holds none, and a
    // link is how a file from elsewhere would be served. O_NONBLOCK: opening a FIFO does not wait for a writer.
    const ScopedFd dir{::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)};
    if (dir.fd < 0)
        return HttpResponse::text(
            404, "no such file: " + name + " (the viewer is not installed: deploy/install-deps.sh bundles it)\n");
    const ScopedFd file{::openat(dir.fd, name.c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC)};
    struct stat info {};
    if (file.fd < 0 || ::fstat(file.fd, &info) != 0 || !S_ISREG(info.st_mode)) return not_found(name);
    const std::string etag = "\"" + std::to_string(info.st_size) + "-" + std::to_string(info.st_mtim.tv_sec) + "." +
                             std::to_string(info.st_mtim.tv_nsec) + "\"";
    HttpResponse response;
    response.headers["ETag"] = etag;
    response.headers["Cache-Control"] = "no-cache";
    const auto match = request.headers.find("if-none-match");
    if (match != request.headers.end() && match->second == etag) {
        response.status = 304;
        response.content_type.clear();
        return response;
    }
    response.body.resize(std::size_t(info.st_size));
    std::size_t done = 0;
    while (done < response.body.size()) {
        const ssize_t n = ::read(file.fd, response.body.data() + done, response.body.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) return HttpResponse::text(500, "cannot read " + name + "\n");
        if (n == 0) break;  // shortened while read: what is there
        done += std::size_t(n);
    }
    response.body.resize(done);
    response.content_type = content_type_of(name);
    return response;
}

}  // namespace

std::string content_type_of(const std::string& name) {
    static const std::pair<const char*, const char*> kTypes[] = {
        {".html", "text/html; charset=utf-8"},
        {".js", "text/javascript; charset=utf-8"},
        {".css", "text/css; charset=utf-8"},
        {".json", "application/json"},
        {".map", "application/json"},
        {".wasm", "application/wasm"},
        {".png", "image/png"},
        {".svg", "image/svg+xml"},
        {".txt", "text/plain; charset=utf-8"},
    };
    for (const auto& [extension, type] : kTypes)
        if (name.ends_with(extension)) return type;
    return "application/octet-stream";
}

void add_static_routes(HttpRouter& router, const std::string& prefix, const std::string& folder) {
    router.add("GET", prefix, [prefix](const HttpRequest& request) {
        HttpResponse response = HttpResponse::text(301, "moved to " + prefix + "/\n");
        response.headers["Location"] = prefix + "/" + (request.query.empty() ? "" : "?" + request.query);
        return response;
    });
    router.add("GET", prefix + "/",
               [folder](const HttpRequest& request) { return serve_file(request, folder, "index.html"); });
    router.add("GET", prefix + "/{name}",
               [folder](const HttpRequest& request) { return serve_file(request, folder, request.params.at("name")); });
}

}  // namespace scalestain
