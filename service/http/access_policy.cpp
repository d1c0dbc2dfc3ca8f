#include "service/http/access_policy.hpp"

#include "service/common/header_text.hpp"
#include "service/common/log.hpp"
#include "service/http/cors.hpp"

namespace scalestain {

namespace {

bool under(std::string_view path, std::string_view prefix) {
    return path == prefix ||
           (path.substr(0, prefix.size()) == prefix && path.size() > prefix.size() && path[prefix.size()] == '/');
}

constexpr std::string_view kRealm = "Bearer realm=\"scalestain\"";

// The token of an Authorization value "Bearer TOKEN"; empty for another scheme. The scheme is
// case-insensitive (RFC 9110 11.1: BEARER and bEaReR are Bearer), the token follows one or more spaces
// (RFC 6750 2.1).
std::string_view bearer_token(std::string_view value) {
    const auto space = value.find(' ');
    if (space == std::string_view::npos || ascii_lower(value.substr(0, space)) != "bearer") return {};
    value.remove_prefix(space);
    while (!value.empty() && value.front() == ' ') value.remove_prefix(1);
    return value;
}

}  // namespace

std::optional<AccessRole> required_role(std::string_view method, std::string_view path,
                                        std::string_view dicomweb_prefix) {
    if (method == "OPTIONS") return std::nullopt;
    if (path == "/healthz" || path == "/readyz" || under(path, "/viewer")) return std::nullopt;
    if (under(path, dicomweb_prefix)) return method == "POST" ? AccessRole::Ingest : AccessRole::Viewer;
    return AccessRole::Ops;
}

AccessGate::AccessGate(std::vector<AccessToken> tokens, std::string dicomweb_prefix, MetricFamily<Counter>* failures,
                       std::vector<std::string> cors_origins)
    : tokens_(std::move(tokens)),
      dicomweb_prefix_(std::move(dicomweb_prefix)),
      failures_(failures),
      cors_origins_(std::move(cors_origins)) {}

std::optional<HttpResponse> AccessGate::check(HttpRequest& request) const {
    const std::optional<AccessRole> needed = required_role(request.method, request.path, dicomweb_prefix_);
    if (!needed) return std::nullopt;
    const auto refuse = [&](int status, std::string_view reason, std::string_view code, const std::string& message,
                            std::string_view challenge) {
        if (failures_) failures_->with({std::string(reason)}).inc();
        log_warn("http_auth_failed", {{"reason", reason},
                                      {"token_name", request.principal},
                                      {"certificate", request.client_certificate},
                                      {"client", request.client},
                                      {"method", request.method},
                                      {"path", request.path}});
        auto r = HttpResponse::json(status, http_error_body(code, message));
        if (!challenge.empty()) r.headers["WWW-Authenticate"] = std::string(challenge);
        add_cors(cors_origins_, request, r);
        return std::optional<HttpResponse>(std::move(r));
    };
    const auto header = request.headers.find("authorization");
    std::string_view token;
    if (header != request.headers.end()) token = bearer_token(header->second);
    // A token sent decides (it is the request's own credential); else the connection's client certificate.
    const AccessToken* found = nullptr;
    if (!token.empty()) {
        found = find_token(tokens_, token);
        if (!found)
            return refuse(401, "invalid", "unauthorized", "the bearer token is not known",
                          std::string(kRealm) + ", error=\"invalid_token\"");
    } else if (!request.client_certificate.empty()) {
        found = find_certificate(tokens_, request.client_certificate);
        if (!found)
            return refuse(401, "unknown_certificate", "unauthorized",
                          "the client certificate's subject is not in the tokens file; a bearer token is required",
                          kRealm);
    } else {
        return refuse(401, "missing", "unauthorized", "a bearer token or a client certificate is required", kRealm);
    }
    request.principal = found->name;
    if (found->role != *needed)
        return refuse(403, "forbidden", "forbidden",
                      std::string(found->subject.empty() ? "token '" : "certificate '") + found->name + "' (role " +
                          std::string(to_string(found->role)) + ") may not " + request.method + " " + request.path +
                          ": role " + std::string(to_string(*needed)) + " needed",
                      "");
    return std::nullopt;
}

HttpGate AccessGate::as_router_gate() const {
    return [this](HttpRequest& request) { return check(request); };
}

}  // namespace scalestain
