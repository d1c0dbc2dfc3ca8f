#include "service/http/router.hpp"

#include "pipeline/base/error.hpp"
#include "service/common/error_status.hpp"
#include "service/common/json_text.hpp"
#include "service/http/forwarded.hpp"

namespace scalestain {

HttpResponse HttpResponse::text(int status, std::string body) {
    HttpResponse r;
    r.status = status;
    r.body = std::move(body);
    return r;
}

HttpResponse HttpResponse::json(int status, std::string body) {
    HttpResponse r;
    r.status = status;
    r.content_type = "application/json";
    r.body = std::move(body);
    return r;
}

std::string whole_body(HttpResponse& response) {
    std::string out = std::move(response.body);
    if (response.stream) {
        for (std::string piece = response.stream(); !piece.empty(); piece = response.stream()) out += piece;
        response.stream = nullptr;
    }
    return out;
}

std::string http_error_body(std::string_view code, std::string_view message) {
    return json_text({{"error", code}, {"message", message}});
}

namespace {

std::vector<std::string> path_segments(std::string_view path) {
    std::vector<std::string> out;
    if (path.empty() || path.front() != '/') return out;
    std::size_t start = 1;
    while (start <= path.size()) {
        const auto slash = path.find('/', start);
        const auto end = slash == std::string_view::npos ? path.size() : slash;
        out.emplace_back(path.substr(start, end - start));
        if (slash == std::string_view::npos) break;
        start = slash + 1;
    }
    if (out.size() == 1 && out[0].empty()) out.clear();  // "/"
    return out;
}

bool is_param(const std::string& segment) {
    return segment.size() > 2 && segment.front() == '{' && segment.back() == '}';
}

bool matches(const std::vector<std::string>& pattern, const std::vector<std::string>& path,
             std::map<std::string, std::string>* params) {
    if (pattern.size() != path.size()) return false;
    for (std::size_t i = 0; i < pattern.size(); ++i) {
        if (is_param(pattern[i])) {
            if (path[i].empty()) return false;
            if (params) (*params)[pattern[i].substr(1, pattern[i].size() - 2)] = path[i];
        } else if (pattern[i] != path[i]) {
            return false;
        }
    }
    return true;
}

}  // namespace

void HttpRouter::add(std::string method, std::string pattern, HttpHandler handler) {
    if (pattern.empty() || pattern.front() != '/')
        throw Error(ErrorCode::InvalidArgument, "route pattern '" + pattern + "' must start with '/'");
    auto segments = path_segments(pattern);
    for (const auto& r : routes_)
        if (r.method == method && r.segments == segments)
            throw Error(ErrorCode::InvalidArgument, "route " + method + " " + pattern + " is added twice");
    routes_.push_back(Route{std::move(method), std::move(segments), std::move(handler)});
}

void HttpRouter::set_gate(HttpGate gate) { gate_ = std::move(gate); }

void HttpRouter::set_forwarding(std::shared_ptr<const ForwardedPolicy> policy) { forwarding_ = std::move(policy); }

HttpResponse HttpRouter::dispatch(HttpRequest request) const {
    static const ForwardedPolicy kNoProxy;
    (forwarding_ ? *forwarding_ : kNoProxy).apply(request);
    if (gate_) {
        try {
            if (auto refused = gate_(request)) return std::move(*refused);
        } catch (const std::exception& e) {
            return HttpResponse::json(500, http_error_body("internal", e.what()));
        }
    }
    const auto segments = path_segments(request.path);
    const std::string method = request.method == "HEAD" ? "GET" : request.method;
    std::string allowed;
    for (const auto& route : routes_) {
        if (!matches(route.segments, segments, nullptr)) continue;
        if (route.method != method) {
            allowed += (allowed.empty() ? "" : ", ") + route.method;
            continue;
        }
        matches(route.segments, segments, &request.params);
        try {
            return route.handler(request);
        } catch (const Error& e) {
            return HttpResponse::json(http_status(e.code()), http_error_body(to_string(e.code()), e.what()));
        } catch (const std::exception& e) {
            return HttpResponse::json(500, http_error_body("internal", e.what()));
        } catch (...) {
            return HttpResponse::json(500, http_error_body("internal", "unknown exception"));
        }
    }
    if (!allowed.empty()) {
        auto r = HttpResponse::json(
            405, http_error_body("method_not_allowed", request.method + " is not allowed on " + request.path));
        r.headers["Allow"] = allowed;
        return r;
    }
    return HttpResponse::json(404, http_error_body("not_found", "no resource at " + request.path));
}

}  // namespace scalestain
