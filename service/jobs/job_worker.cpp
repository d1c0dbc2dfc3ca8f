#include "service/jobs/job_worker.hpp"

#include <unistd.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <limits>

#include "dicom/read/wsi_series_reader.hpp"
#include "pipeline/base/error.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/jobs/instance_intake.hpp"
#include "service/store/instance_store.hpp"
#include "service/common/log.hpp"
#include "service/common/metrics.hpp"
#include "service/convert/slide_converter.hpp"
#include "service/store/storage_layout.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;

constexpr JobState kAllStates[] = {JobState::Queued, JobState::Running, JobState::Done, JobState::Failed,
                                   JobState::Skipped};
constexpr const char* kInterrupted = "interrupted: daemon stopping";
// Share of a job's progress given to the conversion; storing and queueing the results is the rest.
constexpr double kConversionShare = 0.9;

// The folder a job converts into, removed with what it holds when the job ends (the derived files that
// were stored have been moved out of it by then).
class StagingFolder {
public:
    explicit StagingFolder(fs::path path) : path_(std::move(path)) {
        std::error_code ec;
        fs::remove_all(path_, ec);  // leftovers of an attempt that crashed
        fs::create_directories(path_, ec);
        if (ec)
            throw Error(errno_code(ec.value()), "cannot create staging folder " + path_.string() + ": " + ec.message());
    }
    ~StagingFolder() {
        std::error_code ec;
        fs::remove_all(path_, ec);
    }
    StagingFolder(const StagingFolder&) = delete;
    StagingFolder& operator=(const StagingFolder&) = delete;
    const fs::path& path() const noexcept { return path_; }

private:
    fs::path path_;
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The defaults with the stain, channel and importance mapping the job's plan sets in place of theirs.
ConversionParams planned(const ConversionParams& defaults, const JobPlan& plan) {
    ConversionParams p = defaults;
    if (!plan.stain.empty()) p.stain = plan.stain;
    if (!plan.channel.empty()) p.channel = plan.channel;
    if (plan.range) p.range = *plan.range;
    if (plan.gate) p.gate = *plan.gate;
    if (plan.estimate_vectors) p.estimate_vectors = *plan.estimate_vectors;
    if (plan.estimate_floor) p.estimate_floor = *plan.estimate_floor;
    return p;
}

std::string joined(const std::vector<std::string>& items) {
    std::string out;
    for (const std::string& s : items) out += (out.empty() ? "" : ",") + s;
    return out;
}

}  // namespace

void publish_job_counts(JobQueue& queue, DaemonMetrics& metrics) {
    const auto counts = queue.counts();
    for (JobState state : kAllStates) {
        const auto it = counts.find(state);
        metrics.jobs.with({to_string(state)}).set(it == counts.end() ? 0.0 : double(it->second));
    }
}

std::string derived_content_datetime(std::int64_t first_received_at_ms) {
    const std::time_t t = std::time_t(first_received_at_ms / 1000);
    std::tm local{};
    localtime_r(&t, &local);
    char buffer[16];
    std::strftime(buffer, sizeof buffer, "%Y%m%d%H%M%S", &local);
    return buffer;
}

JobWorkers::JobWorkers(InstanceStore& store, InstanceCatalog& catalog, JobQueue& queue, Outbox& outbox,
                       DaemonMetrics& metrics, JobWorkerOptions options)
    : store_(store),
      catalog_(catalog),
      queue_(queue),
      metrics_(metrics),
      options_(std::move(options)),
      publisher_(store, catalog, outbox, read_instance_meta,
                 PublisherOptions{options_.destinations, options_.on_outbox_enqueued}),
      faults_(options_.fault_backoff) {
    if (options_.workers < 1)
        throw Error(ErrorCode::InvalidArgument,
                    "jobs.workers must be at least 1, got " + std::to_string(options_.workers));
}

JobWorkers::~JobWorkers() { stop(); }

void JobWorkers::start() {
    if (!threads_.empty()) throw Error(ErrorCode::Internal, "job workers started twice");
    for (int i = 0; i < options_.workers; ++i) threads_.emplace_back([this] { loop(); });
}

void JobWorkers::wake() {
    {
        std::lock_guard lock(mutex_);
        woken_ = true;
    }
    wake_.notify_all();
}

void JobWorkers::begin_stop() {
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
    }
    wake_.notify_all();
}

void JobWorkers::stop() {
    begin_stop();
    for (std::thread& t : threads_)
        if (t.joinable()) t.join();
    threads_.clear();
}

void JobWorkers::loop() {
    while (!stopping_) {
        std::optional<Job> ran;
        try {
            ran = run_one();
        } catch (const std::exception& e) {
            log_error("job_claim_failed", {{"message", e.what()}});
        }
        if (ran) continue;
        std::unique_lock lock(mutex_);
        wake_.wait_for(lock, options_.idle_poll, [this] { return woken_ || stopping_.load(); });
        woken_ = false;
    }
}

std::optional<Job> JobWorkers::run_one() {
    std::optional<Job> job = queue_.claim_next();
    if (!job) return std::nullopt;
    run(*job);
    publish_job_counts(queue_, metrics_);
    return queue_.get(job->id);
}

void JobWorkers::pause_after_strip() {
    if (options_.strip_delay.count() > 0) wait_unless_stopping(options_.strip_delay);
}

bool JobWorkers::wait_unless_stopping(std::chrono::milliseconds delay) {
    std::unique_lock lock(mutex_);
    return !wake_.wait_for(lock, delay, [this] { return stopping_.load(); });
}

void JobWorkers::postpone_for_fault(const Job& job, const std::exception& fault,
                                    std::chrono::steady_clock::time_point t0) {
    const WallTime now = WallClock::now();
    const std::chrono::seconds delay = faults_.record(fault.what(), now);
    // From the shared state, not 1: another worker may have cleared it since.
    metrics_.storage_fault.set(faults_.active() ? 1 : 0);
    metrics_.job_fault_retries.inc();
    const std::string reason = "storage fault, retried in " + std::to_string(delay.count()) + " s: " + fault.what();
    // The index may be what fails: then the job stays running in it until the index takes the change
    // (or, if the workers stop first, until the next start's recovery requeues it).
    for (std::chrono::milliseconds pause{100};; pause = std::min<std::chrono::milliseconds>(pause * 2, delay)) {
        try {
            const JobState state = queue_.defer(job.id, now + delay, reason);
            log_warn("job_postponed", {{"job", job.id},
                                       {"series", job.series_instance_uid},
                                       {"reason", fault.what()},
                                       {"retry_in_s", delay.count()},
                                       {"state", to_string(state)},
                                       {"attempts", job.attempts - 1},
                                       {"duration_s", seconds_since(t0)}});
            return;
        } catch (const std::exception& e) {
            log_error("job_postpone_failed", {{"job", job.id}, {"message", e.what()}});
        }
        if (!wait_unless_stopping(pause)) return;
    }
}

bool JobWorkers::deferred_for_gaps(const Job& job, const WsiSeries& series) {
    const std::vector<std::string> gaps = pyramid_gaps(series);
    if (gaps.empty() || options_.incomplete_grace.count() <= 0) return false;
    const WallTime now = WallClock::now();
    const WallTime deadline = queue_.last_activity(job.series_instance_uid).value_or(now) + options_.incomplete_grace;
    if (now >= deadline) {
        log_info("conversion_note", {{"job", job.id},
                                     {"series", job.series_instance_uid},
                                     {"note", "pyramid lacks levels between " + joined(gaps) +
                                                  " after jobs.incomplete_grace_seconds: converting what is there"}});
        return false;
    }
    const WallTime until = std::min(deadline, now + options_.incomplete_recheck);
    const JobState state = queue_.defer(job.id, until, "waiting for missing levels (" + joined(gaps) + ")");
    log_info("job_deferred", {{"job", job.id},
                              {"series", job.series_instance_uid},
                              {"gaps", joined(gaps)},
                              {"state", to_string(state)},
                              {"grace_left_s", std::chrono::duration<double>(deadline - now).count()}});
    return true;
}

void JobWorkers::run(const Job& job) {
    const auto t0 = std::chrono::steady_clock::now();
    const ConversionParams params = planned(options_.defaults, job.plan);
    log_info("job_started", {{"job", job.id},
                             {"series", job.series_instance_uid},
                             {"attempt", job.attempts},
                             {"stain", params.stain},
                             {"channel", params.channel},
                             {"rule", job.plan.rule.empty() ? std::string("defaults") : job.plan.rule}});
    publish_job_counts(queue_, metrics_);
    try {
        const std::vector<StoredInstance> instances = catalog_.instances_of_series(job.series_instance_uid);
        if (instances.empty())
            throw Error(ErrorCode::NotFound, "series " + job.series_instance_uid + " has no stored instances");
        std::vector<std::string> paths;
        std::int64_t first_received = std::numeric_limits<std::int64_t>::max();
        for (const StoredInstance& inst : instances) {
            paths.push_back(inst.path);
            first_received = std::min(first_received, inst.received_at_ms);
        }
        const WsiSeries series = read_single_series(paths);
        if (deferred_for_gaps(job, series)) return;
        // Named by this process (store_lock.hpp): recovery leaves the folders of a live writer alone.
        const StagingFolder staging(fs::path(store_.root()) / kTempFolder /
                                    ("job-" + std::to_string(::getpid()) + "-" + std::to_string(job.id)));

        ConversionOptions o;
        o.threads = options_.threads_per_job;
        o.output_directory = staging.path().string();
        o.content_datetime = derived_content_datetime(first_received);
        o.cancel = &stopping_;
        // Each progress row is a synchronous index write: record whole percents only.
        int last_percent = -1;
        o.on_progress = [&](const ConversionProgress& p) {
            const double fraction =
                p.strips_total ? kConversionShare * double(p.strips_done) / double(p.strips_total) : 0;
            if (int(fraction * 100) != last_percent) {
                last_percent = int(fraction * 100);
                queue_.progress(job.id, fraction);
            }
            pause_after_strip();
        };
        o.on_note = [&job](const std::string& note) {
            log_info("conversion_note", {{"job", job.id}, {"series", job.series_instance_uid}, {"note", note}});
        };
        const ConversionResult result = convert_series(series, params, o);

        const Publication published = publisher_.publish(
            {job.id, job.series_instance_uid, series.study_instance_uid, staging.path().string()}, result);
        queue_.complete(job.id, published.derived_series);
        if (faults_.clear()) {
            metrics_.storage_fault.set(faults_.active() ? 1 : 0);
            log_info("storage_fault_cleared", {{"job", job.id}, {"series", job.series_instance_uid}});
        }
        const double seconds = seconds_since(t0);
        metrics_.job_duration.observe(seconds);
        metrics_.megapixels_processed.inc(double(result.pixels_deconvolved) / 1e6);
        log_info("job_finished", {{"job", job.id},
                                  {"series", job.series_instance_uid},
                                  {"derived_series", joined(published.derived_series)},
                                  {"instances", published.stored},
                                  {"withdrawn", published.withdrawn},
                                  {"tiles", result.tiles_written},
                                  {"megapixels", double(result.pixels_deconvolved) / 1e6},
                                  {"duration_s", seconds}});
    } catch (const ConversionCancelled&) {
        const JobState state = queue_.release(job.id, kInterrupted);
        log_info("job_checkpointed", {{"job", job.id},
                                      {"series", job.series_instance_uid},
                                      {"state", to_string(state)},
                                      {"duration_s", seconds_since(t0)}});
    } catch (const std::exception& e) {
        if (is_storage_fault(e)) return postpone_for_fault(job, e, t0);
        const Error* error = dynamic_cast<const Error*>(&e);
        const ErrorCode code = error ? error->code() : ErrorCode::Internal;
        const JobState state = queue_.fail(job.id, e.what());
        log_error("job_failed", {{"job", job.id},
                                 {"series", job.series_instance_uid},
                                 {"error", to_string(code)},
                                 {"reason", e.what()},
                                 {"state", to_string(state)},
                                 {"attempt", job.attempts},
                                 {"duration_s", seconds_since(t0)}});
    }
}

}  // namespace scalestain
