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

std::string time_json(const std::optional<WallTime>& t) {
    return t ? number_text(double(to_index_time(*t))) : std::string("null");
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

std::string job_json(const Job& job, const std::vector<DeliverySummary>* deliveries, std::string_view base_path) {
    std::string out = "{\"id\":" + std::to_string(job.id);
    out += ",\"state\":" + json_quote(to_string(job.state));
    out += ",\"series\":" + json_quote(job.series_instance_uid);
    out += ",\"study\":" + json_quote(job.study_instance_uid);
    out += ",\"attempts\":" + std::to_string(job.attempts);
    out += ",\"interruptions\":" + std::to_string(job.interruptions);
    out += ",\"progress\":" + number_text(job.progress);
    out += ",\"error\":" + json_quote(job.error);
    out += ",\"derived_series\":[";
    for (std::size_t i = 0; i < job.derived_series.size(); ++i)
        out += (i ? "," : "") + json_quote(job.derived_series[i]);
    out += "],\"plan\":{\"stain\":" + json_quote(job.plan.stain) + ",\"channel\":" + json_quote(job.plan.channel) +
           ",\"rule\":" + json_quote(job.plan.rule);
    // The rule's importance mapping, null when the job takes the workers' processing.od_background/od_full.
    out += ",\"od_background\":" + (job.plan.range ? number_text(job.plan.range->od_background) : std::string("null"));
    out += ",\"od_full\":" + (job.plan.range ? number_text(job.plan.range->od_full) : std::string("null"));
    // The rule's spatial gate, null when the job takes the workers' processing.gate*.
    out += ",\"gate\":";
    if (job.plan.gate)
        out += "{\"kind\":\"" + std::string(gate_kind_name(job.plan.gate->kind)) +
               "\",\"size\":" + std::to_string(job.plan.gate->size) +
               ",\"floor\":" + number_text(job.plan.gate->od_floor) + "}";
    else out += "null";
    out += "}";
    out += ",\"created_at_ms\":" + time_json(job.created_at);
    out += ",\"started_at_ms\":" + time_json(job.started_at);
    out += ",\"finished_at_ms\":" + time_json(job.finished_at);
    const std::string viewer = job_viewer_url(job, base_path);
    out += ",\"viewer_url\":" + (viewer.empty() ? std::string("null") : json_quote(viewer));
    if (deliveries) {
        out += ",\"deliveries\":[";
        for (std::size_t i = 0; i < deliveries->size(); ++i) {
            const DeliverySummary& d = (*deliveries)[i];
            out += std::string(i ? "," : "") + "{\"destination\":" + json_quote(d.destination) +
                   ",\"pending\":" + std::to_string(d.pending) + ",\"sent\":" + std::to_string(d.sent) +
                   ",\"failed\":" + std::to_string(d.failed) + ",\"last_error\":" + json_quote(d.last_error) + "}";
        }
        out += "]";
    }
    out += "}";
    return out;
}

void add_job_routes(HttpRouter& router, JobQueue& queue, Outbox* outbox) {
    auto json_of = [outbox](const Job& job, const HttpRequest& request) {
        if (!outbox) return job_json(job, nullptr, request.base_path);
        const std::vector<DeliverySummary> deliveries = outbox->deliveries(job.derived_series);
        return job_json(job, &deliveries, request.base_path);
    };
    router.add("GET", "/api/v1/jobs", [&queue, json_of](const HttpRequest& request) {
        const auto [filter, limit] = list_parameters(request.query);
        std::string body = "{\"jobs\":[";
        bool first = true;
        for (const Job& job : queue.list(filter, limit)) {
            if (!first) body += ',';
            first = false;
            body += json_of(job, request);
        }
        body += "]}";
        return HttpResponse::json(200, std::move(body));
    });
    router.add("GET", "/api/v1/jobs/{id}", [&queue, json_of](const HttpRequest& request) {
        const std::int64_t id = positive_number(request.params.at("id"), "job id");
        return HttpResponse::json(200, json_of(queue.get(id), request));
    });
    // Changes a job: audited, refusals too, with who asked (the ops role, access_policy.cpp).
    router.add("POST", "/api/v1/jobs/{id}/retry", [&queue, json_of](const HttpRequest& request) {
        const std::string detail = "retry job " + request.params.at("id");
        try {
            const Job job = queue.retry(positive_number(request.params.at("id"), "job id"));
            audit({request.principal, "JOB-RETRY", job.study_instance_uid, job.series_instance_uid, request.client,
                   "200", detail});
            log_info("job_retried", {{"job", job.id}, {"series", job.series_instance_uid}, {"by", request.principal}});
            return HttpResponse::json(200, json_of(job, request));
        } catch (const Error& e) {
            audit({request.principal, "JOB-RETRY", "", "", request.client, std::to_string(http_status(e.code())),
                   detail + ": " + e.what()});
            throw;
        }
    });
}

}  // namespace scalestain
