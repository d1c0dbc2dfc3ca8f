// Prometheus metrics in text exposition format 0.0.4. A MetricsRegistry owns metric families (a name, a
// help text, label names, and one child per combination of label values); render() is what GET /metrics
// returns. Updating a metric is lock-free (atomics); looking a labelled child up takes a lock, so hot paths
// keep the reference `with()` returns (children live as long as the registry). Every member is thread-safe.
// DaemonMetrics, at the end, is the daemon's one list of metrics that every part of it increments.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "pipeline/base/error.hpp"

namespace scalestain {

// A monotonically increasing value.
class Counter {
public:
    void inc(double amount = 1.0) noexcept { value_.fetch_add(amount, std::memory_order_relaxed); }
    double value() const noexcept { return value_.load(std::memory_order_relaxed); }

private:
    std::atomic<double> value_{0.0};
};

// A value that goes up and down.
class Gauge {
public:
    void set(double value) noexcept { value_.store(value, std::memory_order_relaxed); }
    void inc(double amount = 1.0) noexcept { value_.fetch_add(amount, std::memory_order_relaxed); }
    void dec(double amount = 1.0) noexcept { value_.fetch_sub(amount, std::memory_order_relaxed); }
    double value() const noexcept { return value_.load(std::memory_order_relaxed); }

private:
    std::atomic<double> value_{0.0};
};

// Observations counted into buckets with fixed upper bounds (and an implicit +Inf bucket).
class Histogram {
public:
    // `upper_bounds` must be strictly increasing and finite. Throws Error(InvalidArgument) otherwise.
    explicit Histogram(std::vector<double> upper_bounds);
    void observe(double value) noexcept;

    const std::vector<double>& upper_bounds() const noexcept { return bounds_; }
    // Cumulative counts, one per upper bound followed by the +Inf bucket (== count()).
    std::vector<std::uint64_t> cumulative_counts() const;
    double sum() const noexcept { return sum_.load(std::memory_order_relaxed); }
    std::uint64_t count() const noexcept { return count_.load(std::memory_order_relaxed); }

private:
    std::vector<double> bounds_;
    std::unique_ptr<std::atomic<std::uint64_t>[]> buckets_;  // per bucket, not cumulative; last is +Inf
    std::atomic<double> sum_{0.0};
    std::atomic<std::uint64_t> count_{0};
};

// A gauge computed when metrics are rendered. A callback that throws leaves its sample out of that scrape.
using GaugeCallback = std::function<double()>;

enum class MetricType { Counter, Gauge, Histogram };

// The children of one metric name, one per combination of label values.
template <class Metric>
class MetricFamily {
public:
    MetricFamily(std::vector<std::string> label_names, std::function<std::unique_ptr<Metric>()> make)
        : label_names_(std::move(label_names)), make_(std::move(make)) {}

    // The child with these label values (created at zero on first use), in the order of the label names.
    // Throws Error(InvalidArgument) when the number of values differs from the number of label names.
    Metric& with(const std::vector<std::string>& label_values);

    const std::vector<std::string>& label_names() const noexcept { return label_names_; }
    // Calls fn(label_values, metric) for each child, in label-value order.
    template <class Fn>
    void for_each(Fn&& fn) const {
        std::lock_guard lock(mutex_);
        for (const auto& [values, metric] : children_) fn(values, *metric);
    }

private:
    std::vector<std::string> label_names_;
    std::function<std::unique_ptr<Metric>()> make_;
    mutable std::mutex mutex_;
    std::map<std::vector<std::string>, std::unique_ptr<Metric>> children_;
};

class MetricsRegistry {
public:
    MetricsRegistry();
    ~MetricsRegistry();
    MetricsRegistry(const MetricsRegistry&) = delete;
    MetricsRegistry& operator=(const MetricsRegistry&) = delete;

    // Registration. Names must match [a-zA-Z_:][a-zA-Z0-9_:]*, label names [a-zA-Z_][a-zA-Z0-9_]* (not
    // starting with "__", not "le"), and a name is registered once. Throws Error(InvalidArgument)
    // otherwise. The returned references stay valid as long as the registry.
    Counter& counter(const std::string& name, const std::string& help);
    Gauge& gauge(const std::string& name, const std::string& help);
    Histogram& histogram(const std::string& name, const std::string& help, std::vector<double> upper_bounds);
    MetricFamily<Counter>& counter_family(const std::string& name, const std::string& help,
                                          std::vector<std::string> label_names);
    MetricFamily<Gauge>& gauge_family(const std::string& name, const std::string& help,
                                      std::vector<std::string> label_names);
    // A gauge whose value `callback` computes at render time (called on the rendering thread, so it must
    // be thread-safe). set_gauge_callback replaces it later; without a callback the gauge is left out.
    void callback_gauge(const std::string& name, const std::string& help, GaugeCallback callback = {});
    void set_gauge_callback(const std::string& name, GaugeCallback callback);

    // Every family in registration order, as text exposition format 0.0.4 (# HELP, # TYPE, samples),
    // ending with a newline. Families without samples (a labelled family nobody used yet) keep their HELP
    // and TYPE lines.
    std::string render() const;

private:
    struct Entry;
    Entry& add(const std::string& name, const std::string& help, MetricType type,
               const std::vector<std::string>& label_names);

    mutable std::mutex mutex_;
    std::vector<std::unique_ptr<Entry>> entries_;
};

template <class Metric>
Metric& MetricFamily<Metric>::with(const std::vector<std::string>& label_values) {
    if (label_values.size() != label_names_.size())
        throw Error(ErrorCode::InvalidArgument, "metric needs " + std::to_string(label_names_.size()) +
                                                    " label values, got " + std::to_string(label_values.size()));
    std::lock_guard lock(mutex_);
    auto& slot = children_[label_values];
    if (!slot) slot = make_();
    return *slot;
}

// Content-Type of render()'s text.
inline constexpr const char* kMetricsContentType = "text/plain; version=0.0.4; charset=utf-8";

// The daemon's metrics, registered once in `registry` (which must outlive this). Members are for the DICOM
// server, the store, the jobs and the outbox to update; storage gauges are callbacks set by whoever knows
// the storage (set_storage_probes).
struct DaemonMetrics {
    explicit DaemonMetrics(MetricsRegistry& registry);

    // Upper bounds of scalestain_job_duration_seconds: 1 s to 2 h, conversions of small to whole slides.
    static std::vector<double> job_duration_buckets();

    // used/free bytes of the storage folder, computed at scrape time.
    void set_storage_probes(GaugeCallback bytes_used, GaugeCallback bytes_free);

    MetricsRegistry& registry;
    Counter& instances_received;               // scalestain_instances_received_total
    Counter& bytes_received;                   // scalestain_bytes_received_total
    MetricFamily<Counter>& instances_refused;  // scalestain_instances_refused_total{reason}
    Gauge& associations_active;                // scalestain_associations_active
    // scalestain_dicom_associations{state}: the slots of dicom.max_associations in use, "handshake"
    // (A-ASSOCIATE-RQ awaited) and "active".
    MetricFamily<Gauge>& dicom_associations;
    Counter& handshake_timeouts;                // scalestain_dicom_handshake_timeouts_total
    Counter& tls_handshake_failures;            // scalestain_dicom_tls_handshake_failures_total
    MetricFamily<Gauge>& jobs;                  // scalestain_jobs{state}
    Histogram& job_duration;                    // scalestain_job_duration_seconds
    Counter& megapixels_processed;              // scalestain_megapixels_processed_total
    Gauge& storage_fault;                       // scalestain_storage_fault: 1 while one holds jobs back
    Counter& job_fault_retries;                 // scalestain_job_fault_retries_total
    Gauge& outbox_depth;                        // scalestain_outbox_depth
    Counter& send_failures;                     // scalestain_send_failures_total
    MetricFamily<Counter>& outbox_failed;       // scalestain_outbox_failed_total{reason}
    MetricFamily<Counter>& http_auth_failures;  // scalestain_http_auth_failures_total{reason}
    // scalestain_http_tls_failures_total{reason}: HTTPS connections refused before any request
    // (plain_http, handshake_timeout, client_certificate, handshake_failed).
    MetricFamily<Counter>& http_tls_failures;
    // scalestain_http_refused_requests_total{reason}: HTTP requests refused from their header, before any
    // route (request smuggling guards and malformed HTTP: HttpServerOptions::refused_requests).
    MetricFamily<Counter>& http_refused_requests;
};

}  // namespace scalestain
