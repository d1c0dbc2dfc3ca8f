#include "service/http/health_routes.hpp"

#include <exception>

#include "service/common/json_text.hpp"

namespace scalestain {

void ReadinessChecks::add(std::string name, Check check) {
    std::lock_guard lock(mutex_);
    checks_.emplace_back(std::move(name), std::move(check));
}

std::vector<ReadinessChecks::Failure> ReadinessChecks::failures() const {
    std::vector<std::pair<std::string, Check>> checks;
    {
        // Copied so that a slow check never blocks add().
        std::lock_guard lock(mutex_);
        checks = checks_;
    }
    std::vector<Failure> out;
    for (const auto& [name, check] : checks) {
        std::string reason;
        try {
            reason = check();
        } catch (const std::exception& e) {
            reason = e.what();
            if (reason.empty()) reason = "check failed";
        } catch (...) {
            reason = "check failed";
        }
        if (!reason.empty()) out.push_back({name, std::move(reason)});
    }
    return out;
}

void add_health_routes(HttpRouter& router, const ReadinessChecks& readiness, const MetricsRegistry& metrics) {
    router.add("GET", "/healthz", [](const HttpRequest&) { return HttpResponse::text(200, "ok\n"); });
    router.add("GET", "/readyz", [&readiness](const HttpRequest&) {
        const auto failing = readiness.failures();
        const bool ready = failing.empty();
        nlohmann::ordered_json body = {{"ready", ready}, {"failing", nlohmann::ordered_json::array()}};
        for (const auto& f : failing) body["failing"].push_back({{"check", f.check}, {"reason", f.reason}});
        return HttpResponse::json(ready ? 200 : 503, json_text(body));
    });
    router.add("GET", "/metrics", [&metrics](const HttpRequest&) {
        HttpResponse r = HttpResponse::text(200, metrics.render());
        r.content_type = kMetricsContentType;
        return r;
    });
}

}  // namespace scalestain
