#include "service/http/cors.hpp"

#include <algorithm>

namespace scalestain {

void add_cors(const std::vector<std::string>& origins, const HttpRequest& request, HttpResponse& response) {
    if (origins.empty()) return;
    const auto origin = request.headers.find("origin");
    if (origin == request.headers.end()) return;
    const bool any = std::find(origins.begin(), origins.end(), "*") != origins.end();
    const bool listed = std::find(origins.begin(), origins.end(), origin->second) != origins.end();
    if (!any && !listed) return;
    response.headers["Access-Control-Allow-Origin"] = any ? "*" : origin->second;
    if (!any)
        response.headers["Vary"] = response.headers.count("Vary") ? response.headers["Vary"] + ", Origin" : "Origin";
    response.headers["Access-Control-Expose-Headers"] =
        "ETag, Content-Type, Content-Length, Content-Location, WWW-Authenticate";
}

}  // namespace scalestain
