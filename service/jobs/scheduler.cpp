#include "service/jobs/scheduler.hpp"

#include <algorithm>
#include <optional>

#include "dicom/core/instance_header.hpp"
#include "pipeline/base/error.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/jobs/job_worker.hpp"
#include "service/common/log.hpp"

namespace scalestain {

Scheduler::Scheduler(InstanceCatalog& catalog, JobQueue& queue, DaemonMetrics& metrics, ProcessingRules rules,
                     SchedulerOptions options)
    : catalog_(catalog), queue_(queue), metrics_(metrics), rules_(std::move(rules)), options_(std::move(options)) {}

Scheduler::~Scheduler() { stop(); }

void Scheduler::start() {
    if (thread_.joinable()) throw Error(ErrorCode::Internal, "scheduler started twice");
    thread_ = std::thread([this] { loop(); });
}

void Scheduler::stop() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
}

void Scheduler::loop() {
    std::unique_lock lock(mutex_);
    while (!stopping_) {
        lock.unlock();
        try {
            run_once(WallClock::now());
        } catch (const std::exception& e) {
            log_error("scheduler_failed", {{"message", e.what()}});
        }
        // Until the next series is due, if that comes before the period is over: a slide is converted as
        // soon as it is stable, not up to a period later.
        // A series due already was just looked at and left (no instance stored yet): it waits the period.
        const WallTime now = WallClock::now();
        WallTime wake = now + options_.period;
        try {
            const std::optional<WallTime> due = queue_.next_due(options_.stable);
            if (due && *due > now) wake = std::min(wake, *due);
        } catch (const std::exception& e) {
            log_error("scheduler_failed", {{"message", e.what()}});
        }
        lock.lock();
        cv_.wait_until(lock, wake, [this] { return stopping_; });
    }
}

std::size_t Scheduler::run_once(WallTime now) {
    std::size_t decided = 0;
    bool queued = false;
    for (const std::string& series : queue_.due_series(now, options_.stable)) {
        ProcessingDecision decision;
        const std::vector<StoredInstance> instances = catalog_.instances_of_series(series);
        if (instances.empty()) continue;  // activity without a stored instance: nothing to convert
        try {
            // Every instance of a slide carries the same specimen and descriptions: one header is enough.
            const StoredInstance& first = instances.front();
            decision = rules_.decide(series_facts(read_instance_header(first.path), first.meta.calling_ae));
        } catch (const Error& e) {
            log_warn("series_unreadable", {{"series", series}, {"reason", e.what()}});
            decision = ProcessingDecision{};  // the workers' defaults
        }
        const std::string rule = decision.rule.empty() ? std::string("defaults") : decision.rule;
        if (decision.skip) {
            queue_.skip(queue_.enqueue_or_requeue(series, JobPlan{{}, {}, decision.rule}), decision.rule);
            log_info("series_skipped", {{"series", series}, {"rule", rule}, {"instances", instances.size()}});
        } else {
            const std::int64_t id = queue_.enqueue_or_requeue(
                series, JobPlan{decision.stain, decision.channel, decision.rule, decision.range, decision.gate,
                                decision.estimate_vectors, decision.estimate_floor});
            log_info("job_queued", {{"job", id},
                                    {"series", series},
                                    {"stain", decision.stain},
                                    {"channel", decision.channel},
                                    {"rule", rule},
                                    {"instances", instances.size()}});
            queued = true;
        }
        ++decided;
    }
    if (decided) publish_job_counts(queue_, metrics_);
    if (queued && options_.on_queued) options_.on_queued();
    return decided;
}

}  // namespace scalestain
