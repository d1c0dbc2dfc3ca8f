#include "service/http/static_files.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <iterator>

namespace scalestain {
namespace {

bool is_safe_name(const std::string& name) {
    if (name.empty() || name.front() == '.' || name.size() > 255) return false;
    return std::all_of(name.begin(), name.end(),
                       [](unsigned char c) { return std::isalnum(c) != 0 || c == '.' || c == '_' || c == '-'; });
}

HttpResponse serve_file(const HttpRequest& request, const std::string& folder, const std::string& name) {
    if (!is_safe_name(name)) return HttpResponse::text(404, "no such file: " + name + "\n");
    const std::string path = folder + "/" + name;
    struct stat info {};
    if (::stat(path.c_str(), &info) != 0 || !S_ISREG(info.st_mode)) {
        return HttpResponse::text(404,
                                  "no such file: " + path + " (the viewer is bundled by deploy/install-deps.sh)\n");
    }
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
    std::ifstream in(path, std::ios::binary);
    response.body.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad()) return HttpResponse::text(500, "cannot read " + path + "\n");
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
