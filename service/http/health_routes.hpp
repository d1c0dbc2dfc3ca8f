// GET /healthz (the process answers), GET /readyz (every readiness check passes) and GET /metrics.
#pragma once

#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "service/http/http_server.hpp"
#include "service/common/metrics.hpp"

namespace scalestain {

// Named conditions the daemon must meet to take work (storage writable, DICOM port listening, ...).
// Thread-safe: checks may be added while /readyz is being served.
class ReadinessChecks {
public:
    // Returns an empty string when ready, else why not. A check that throws counts as failing with its
    // message. Called on an HTTP thread at every /readyz, so it must be quick and thread-safe.
    using Check = std::function<std::string()>;

    struct Failure {
        std::string check;
        std::string reason;
    };

    void add(std::string name, Check check);
    // The failing checks, in the order they were added; empty when ready.
    std::vector<Failure> failures() const;

private:
    mutable std::mutex mutex_;
    std::vector<std::pair<std::string, Check>> checks_;
};

// Adds the three routes. /readyz answers 200 {"ready":true,"failing":[]} or 503 {"ready":false,
// "failing":[{"check":"storage","reason":"..."}]}. `readiness` and `metrics` must outlive the server.
void add_health_routes(HttpRouter& router, const ReadinessChecks& readiness, const MetricsRegistry& metrics);

}  // namespace scalestain
