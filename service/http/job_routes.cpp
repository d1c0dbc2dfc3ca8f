#include "service/http/job_routes.hpp"

#include <charconv>

#include "pipeline/base/error.hpp"
#include "service/common/audit.hpp"
#include "service/common/error_status.hpp"
#include "service/common/json_text.hpp"
#include "service/common/log.hpp"
#include "service/http/query_string.hpp"

namespace scalestain {
namespace {

constexpr std::size_t kDefaultLimit = 100;
constexpr std::size_t kMaxLimit = 1000;

// Milliseconds since the epoch, null when the job has not got there.
nlohmann::ordered_json time_json(const std::optional<WallTime>& t) {
    return t ? nlohmann::ordered_json(to_index_time(*t)) : nlohmann::ordered_json();
}

// A positive decimal number, or Error(InvalidArgument) naming `what`.
std::int64_t positive_number(std::string_view text, const char* what) {
    std::int64_t value = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (ec != std::errc{} || end != text.data() + text.size() || value < 1)
        throw Error(ErrorCode::InvalidArgument,
                    std::string(what) + " must be a positive number, got '" + std::string(text) + "'");
    return value;
}

// The job list's filter from the query string.
std::pair<JobFilter, std::size_t> list_parameters(std::string_view query) {
    JobFilter filter;
    std::size_t limit = kDefaultLimit;
    for (const auto& [key, value] : parse_query(query)) {
        if (key == "state") filter.state = job_state_from(value);
        else if (key == "series") filter.series_instance_uid = value;
        else if (key == "limit") {
            const std::int64_t n = positive_number(value, "limit");
            if (n > std::int64_t(kMaxLimit))
                throw Error(ErrorCode::InvalidArgument, "limit must be at most " + std::to_string(kMaxLimit));
            limit = std::size_t(n);
        } else {
            throw Error(ErrorCode::InvalidArgument, "unknown parameter '" + key + "' (state, series, limit)");
        }
    }
    return {filter, limit};
}

}  // namespace

std::string job_viewer_url(const Job& job, std::string_view base_path) {
    if (job.state != JobState::Done || job.derived_series.empty() || job.study_instance_uid.empty()) return {};
    // UIDs are digits and dots (PS3.5 9.1): nothing in them needs percent-encoding.
    return std::string(base_path) + "/viewer/?study=" + job.study_instance_uid + "&series=" + job.series_instance_uid;
}

nlohmann::ordered_json job_object(const Job& job, const std::vector<DeliverySummary>* deliveries,
                                  std::string_view base_path) {
    using nlohmann::ordered_json;
    ordered_json plan = {{"stain", job.plan.stain}, {"channel", job.plan.channel}, {"rule", job.plan.rule}};
    // The rule's importance mapping, null when the job takes the workers' processing.od_background/od_full.
    plan["od_background"] = job.plan.range ? ordered_json(job.plan.range->od_background) : ordered_json();
    plan["od_full"] = job.plan.range ? ordered_json(job.plan.range->od_full) : ordered_json();
    // The rule's spatial gate, null when the job takes the workers' processing.gate*.
    plan["gate"] = job.plan.gate ? ordered_json{{"kind", gate_kind_name(job.plan.gate->kind)},
                                                {"size", job.plan.gate->size},
                                                {"floor", job.plan.gate->od_floor}}
                                 : ordered_json();
    // The rule's estimates from the slide, null when the job takes the workers' processing.estimate_*.
    plan["estimate_vectors"] = job.plan.estimate_vectors ? ordered_json(*job.plan.estimate_vectors) : ordered_json();
    plan["estimate_floor"] = job.plan.estimate_floor ? ordered_json(*job.plan.estimate_floor) : ordered_json();
    const std::string viewer = job_viewer_url(job, base_path);
    ordered_json out = {{"id", job.id},
                        {"state", to_string(job.state)},
                        {"series", job.series_instance_uid},
                        {"study", job.study_instance_uid},
                        {"attempts", job.attempts},
                        {"interruptions", job.interruptions},
                        {"progress", job.progress},
                        {"error", job.error},
                        {"derived_series", job.derived_series},
                        {"plan", std::move(plan)},
                        {"created_at_ms", time_json(job.created_at)},
                        {"started_at_ms", time_json(job.started_at)},
                        {"finished_at_ms", time_json(job.finished_at)},
                        {"viewer_url", viewer.empty() ? ordered_json() : ordered_json(viewer)}};
    if (deliveries) {
        ordered_json& list = out["deliveries"] = ordered_json::array();
        for (const DeliverySummary& d : *deliveries)
            list.push_back({{"destination", d.destination},
                            {"pending", d.pending},
                            {"sent", d.sent},
                            {"failed", d.failed},
                            {"last_error", d.last_error}});
    }
    return out;
}

std::string job_json(const Job& job, const std::vector<DeliverySummary>* deliveries, std::string_view base_path) {
    return json_text(job_object(job, deliveries, base_path));
}

void add_job_routes(HttpRouter& router, JobQueue& queue, Outbox* outbox) {
    auto json_of = [outbox](const Job& job, const HttpRequest& request) {
        if (!outbox) return job_object(job, nullptr, request.base_path);
        const std::vector<DeliverySummary> deliveries = outbox->deliveries(job.derived_series);
        return job_object(job, &deliveries, request.base_path);
    };
    router.add("GET", "/api/v1/jobs", [&queue, json_of](const HttpRequest& request) {
        const auto [filter, limit] = list_parameters(request.query);
        nlohmann::ordered_json jobs = nlohmann::ordered_json::array();
        for (const Job& job : queue.list(filter, limit)) jobs.push_back(json_of(job, request));
        return HttpResponse::json(200, json_text({{"jobs", std::move(jobs)}}));
    });
    router.add("GET", "/api/v1/jobs/{id}", [&queue, json_of](const HttpRequest& request) {
        const std::int64_t id = positive_number(request.params.at("id"), "job id");
        return HttpResponse::json(200, json_text(json_of(queue.get(id), request)));
    });
    // Changes a job: audited, refusals too, with who asked (the ops role, access_policy.cpp).
    router.add("POST", "/api/v1/jobs/{id}/retry", [&queue, json_of](const HttpRequest& request) {
        const std::string detail = "retry job " + request.params.at("id");
        try {
            const Job job = queue.retry(positive_number(request.params.at("id"), "job id"));
            audit({request.principal, "JOB-RETRY", job.study_instance_uid, job.series_instance_uid, request.client,
                   "200", detail});
            log_info("job_retried", {{"job", job.id}, {"series", job.series_instance_uid}, {"by", request.principal}});
            return HttpResponse::json(200, json_text(json_of(job, request)));
        } catch (const Error& e) {
            audit({request.principal, "JOB-RETRY", "", "", request.client, std::to_string(http_status(e.code())),
                   detail + ": " + e.what()});
            throw;
        }
    });
}

}  // namespace scalestain
