#include "service/common/metrics.hpp"

#include <algorithm>
#include <cmath>

#include "service/common/json_text.hpp"

namespace scalestain {

namespace {

bool valid_name(const std::string& name, bool allow_colon) {
    if (name.empty()) return false;
    for (std::size_t i = 0; i < name.size(); ++i) {
        const char c = name[i];
        const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' || (allow_colon && c == ':');
        const bool digit = c >= '0' && c <= '9';
        if (!(alpha || (i > 0 && digit))) return false;
    }
    return true;
}

std::string escape_help(const std::string& help) {
    std::string out;
    for (const char c : help) {
        if (c == '\\') out += "\\\\";
        else if (c == '\n') out += "\\n";
        else out += c;
    }
    return out;
}

std::string escape_label_value(const std::string& value) {
    std::string out;
    for (const char c : value) {
        if (c == '\\') out += "\\\\";
        else if (c == '"') out += "\\\"";
        else if (c == '\n') out += "\\n";
        else out += c;
    }
    return out;
}

// `{a="x",b="y"}` with an optional extra label (the histogram's le), or "" without labels.
std::string label_text(const std::vector<std::string>& names, const std::vector<std::string>& values,
                       const std::string& extra_name = {}, const std::string& extra_value = {}) {
    if (names.empty() && extra_name.empty()) return {};
    std::string out = "{";
    for (std::size_t i = 0; i < names.size(); ++i) {
        if (i) out += ',';
        out += names[i] + "=\"" + escape_label_value(values[i]) + '"';
    }
    if (!extra_name.empty()) {
        if (!names.empty()) out += ',';
        out += extra_name + "=\"" + escape_label_value(extra_value) + '"';
    }
    out += '}';
    return out;
}

void sample(std::string& out, const std::string& name, const std::string& labels, double value) {
    out += name;
    out += labels;
    out += ' ';
    out += number_text(value);
    out += '\n';
}

std::string_view type_name(MetricType type) {
    switch (type) {
        case MetricType::Counter:
            return "counter";
        case MetricType::Gauge:
            return "gauge";
        case MetricType::Histogram:
            return "histogram";
    }
    return "untyped";
}

}  // namespace

Histogram::Histogram(std::vector<double> upper_bounds) : bounds_(std::move(upper_bounds)) {
    for (std::size_t i = 0; i < bounds_.size(); ++i) {
        if (!std::isfinite(bounds_[i]) || (i > 0 && bounds_[i] <= bounds_[i - 1]))
            throw Error(ErrorCode::InvalidArgument, "histogram bucket bounds must be finite and increasing");
    }
    buckets_ = std::make_unique<std::atomic<std::uint64_t>[]>(bounds_.size() + 1);
    for (std::size_t i = 0; i <= bounds_.size(); ++i) buckets_[i].store(0);
}

void Histogram::observe(double value) noexcept {
    // Buckets are "less than or equal" bounds, as Prometheus defines le.
    const auto it = std::lower_bound(bounds_.begin(), bounds_.end(), value);
    buckets_[static_cast<std::size_t>(it - bounds_.begin())].fetch_add(1, std::memory_order_relaxed);
    sum_.fetch_add(value, std::memory_order_relaxed);
    count_.fetch_add(1, std::memory_order_relaxed);
}

std::vector<std::uint64_t> Histogram::cumulative_counts() const {
    std::vector<std::uint64_t> out(bounds_.size() + 1);
    std::uint64_t total = 0;
    for (std::size_t i = 0; i <= bounds_.size(); ++i) {
        total += buckets_[i].load(std::memory_order_relaxed);
        out[i] = total;
    }
    return out;
}

struct MetricsRegistry::Entry {
    std::string name;
    std::string help;
    MetricType type;
    std::unique_ptr<MetricFamily<Counter>> counters;
    std::unique_ptr<MetricFamily<Gauge>> gauges;
    std::unique_ptr<MetricFamily<Histogram>> histograms;
    std::mutex callback_mutex;
    GaugeCallback callback;
    bool is_callback = false;
};

MetricsRegistry::MetricsRegistry() = default;
MetricsRegistry::~MetricsRegistry() = default;

MetricsRegistry::Entry& MetricsRegistry::add(const std::string& name, const std::string& help, MetricType type,
                                             const std::vector<std::string>& label_names) {
    if (!valid_name(name, true)) throw Error(ErrorCode::InvalidArgument, "invalid metric name '" + name + "'");
    for (const auto& label : label_names) {
        if (!valid_name(label, false) || label.starts_with("__") || label == "le")
            throw Error(ErrorCode::InvalidArgument, "invalid label name '" + label + "' of metric " + name);
    }
    std::lock_guard lock(mutex_);
    for (const auto& e : entries_)
        if (e->name == name) throw Error(ErrorCode::InvalidArgument, "metric " + name + " is registered twice");
    auto entry = std::make_unique<Entry>();
    entry->name = name;
    entry->help = help;
    entry->type = type;
    entries_.push_back(std::move(entry));
    return *entries_.back();
}

MetricFamily<Counter>& MetricsRegistry::counter_family(const std::string& name, const std::string& help,
                                                       std::vector<std::string> label_names) {
    auto& e = add(name, help, MetricType::Counter, label_names);
    e.counters =
        std::make_unique<MetricFamily<Counter>>(std::move(label_names), [] { return std::make_unique<Counter>(); });
    return *e.counters;
}

MetricFamily<Gauge>& MetricsRegistry::gauge_family(const std::string& name, const std::string& help,
                                                   std::vector<std::string> label_names) {
    auto& e = add(name, help, MetricType::Gauge, label_names);
    e.gauges = std::make_unique<MetricFamily<Gauge>>(std::move(label_names), [] { return std::make_unique<Gauge>(); });
    return *e.gauges;
}

Counter& MetricsRegistry::counter(const std::string& name, const std::string& help) {
    return counter_family(name, help, {}).with({});
}

Gauge& MetricsRegistry::gauge(const std::string& name, const std::string& help) {
    return gauge_family(name, help, {}).with({});
}

Histogram& MetricsRegistry::histogram(const std::string& name, const std::string& help,
                                      std::vector<double> upper_bounds) {
    // Validate the bounds before the name is taken, so a bad call leaves the registry unchanged.
    static_cast<void>(Histogram(upper_bounds));
    auto& e = add(name, help, MetricType::Histogram, {});
    e.histograms = std::make_unique<MetricFamily<Histogram>>(
        std::vector<std::string>{}, [bounds = std::move(upper_bounds)] { return std::make_unique<Histogram>(bounds); });
    return e.histograms->with({});
}

void MetricsRegistry::callback_gauge(const std::string& name, const std::string& help, GaugeCallback callback) {
    auto& e = add(name, help, MetricType::Gauge, {});
    e.is_callback = true;
    e.callback = std::move(callback);
}

void MetricsRegistry::set_gauge_callback(const std::string& name, GaugeCallback callback) {
    std::lock_guard lock(mutex_);
    for (auto& e : entries_) {
        if (e->name != name || !e->is_callback) continue;
        std::lock_guard callback_lock(e->callback_mutex);
        e->callback = std::move(callback);
        return;
    }
    throw Error(ErrorCode::NotFound, "no callback gauge named " + name);
}

std::string MetricsRegistry::render() const {
    std::string out;
    std::lock_guard lock(mutex_);
    for (const auto& e : entries_) {
        std::string samples;
        if (e->is_callback) {
            std::lock_guard callback_lock(e->callback_mutex);
            if (!e->callback) continue;
            try {
                sample(samples, e->name, {}, e->callback());
            } catch (...) {
                // Left out of this scrape: a failed probe must not fail the whole exposition.
            }
        } else if (e->counters || e->gauges) {
            auto emit = [&](const std::vector<std::string>& values, const auto& metric) {
                const auto& names = e->counters ? e->counters->label_names() : e->gauges->label_names();
                sample(samples, e->name, label_text(names, values), metric.value());
            };
            if (e->counters) e->counters->for_each(emit);
            else e->gauges->for_each(emit);
        } else if (e->histograms) {
            e->histograms->for_each([&](const std::vector<std::string>& values, const Histogram& h) {
                const auto& names = e->histograms->label_names();
                const auto counts = h.cumulative_counts();
                for (std::size_t i = 0; i < counts.size(); ++i) {
                    const std::string le = i < h.upper_bounds().size() ? number_text(h.upper_bounds()[i]) : "+Inf";
                    sample(samples, e->name + "_bucket", label_text(names, values, "le", le), double(counts[i]));
                }
                sample(samples, e->name + "_sum", label_text(names, values), h.sum());
                sample(samples, e->name + "_count", label_text(names, values), double(h.count()));
            });
        }
        out += "# HELP " + e->name + ' ' + escape_help(e->help) + '\n';
        out += "# TYPE " + e->name + ' ' + std::string(type_name(e->type)) + '\n';
        out += samples;
    }
    return out;
}

std::vector<double> DaemonMetrics::job_duration_buckets() {
    return {1, 5, 15, 30, 60, 120, 300, 600, 1200, 1800, 3600, 7200};
}

DaemonMetrics::DaemonMetrics(MetricsRegistry& r)
    : registry(r),
      instances_received(r.counter("scalestain_instances_received_total", "DICOM instances received and stored")),
      bytes_received(r.counter("scalestain_bytes_received_total", "Bytes of DICOM instances received and stored")),
      instances_refused(
          r.counter_family("scalestain_instances_refused_total", "DICOM instances refused, by reason", {"reason"})),
      associations_active(r.gauge("scalestain_associations_active", "DICOM associations currently open")),
      dicom_associations(r.gauge_family("scalestain_dicom_associations",
                                        "DICOM association slots in use, by state (handshake, active)", {"state"})),
      handshake_timeouts(r.counter("scalestain_dicom_handshake_timeouts_total",
                                   "DICOM connections closed for no A-ASSOCIATE-RQ within the association timeout")),
      tls_handshake_failures(r.counter("scalestain_dicom_tls_handshake_failures_total",
                                       "DICOM connections to the TLS port whose TLS handshake failed (a plain "
                                       "peer, a client certificate missing or not trusted)")),
      jobs(r.gauge_family("scalestain_jobs", "Conversion jobs, by state", {"state"})),
      job_duration(r.histogram("scalestain_job_duration_seconds", "Wall time of finished conversion jobs",
                               job_duration_buckets())),
      megapixels_processed(
          r.counter("scalestain_megapixels_processed_total", "Base-level megapixels of converted series")),
      storage_fault(r.gauge("scalestain_storage_fault",
                            "1 while a storage fault (read-only, not permitted, disk full, index failing) holds "
                            "conversion jobs back, else 0")),
      job_fault_retries(r.counter("scalestain_job_fault_retries_total",
                                  "Conversion jobs put back in the queue by a storage fault, no attempt spent")),
      outbox_depth(r.gauge("scalestain_outbox_depth", "Sends waiting in the outbox")),
      send_failures(r.counter("scalestain_send_failures_total", "Failed C-STORE attempts to destinations")),
      outbox_failed(r.counter_family("scalestain_outbox_failed_total",
                                     "Outbox entries given up (failed for good), by reason", {"reason"})),
      http_auth_failures(r.counter_family("scalestain_http_auth_failures_total",
                                          "HTTP requests refused by the token check: missing, invalid or forbidden",
                                          {"reason"})),
      http_tls_failures(r.counter_family(
          "scalestain_http_tls_failures_total",
          "HTTPS connections refused before any request: plain_http, handshake_timeout, client_certificate "
          "or handshake_failed",
          {"reason"})),
      http_refused_requests(r.counter_family(
          "scalestain_http_refused_requests_total",
          "HTTP requests refused from their header before any route: ambiguous framing (Transfer-Encoding, "
          "Content-Length), a missing or repeated Host, malformed HTTP",
          {"reason"})) {
    // Both states from the start, so that a scrape before the first connection shows 0, not nothing.
    dicom_associations.with({"handshake"});
    dicom_associations.with({"active"});
    r.callback_gauge("scalestain_storage_bytes_used", "Bytes used by stored instances");
    r.callback_gauge("scalestain_storage_bytes_free", "Bytes free on the storage file system");
}

void DaemonMetrics::set_storage_probes(GaugeCallback bytes_used, GaugeCallback bytes_free) {
    registry.set_gauge_callback("scalestain_storage_bytes_used", std::move(bytes_used));
    registry.set_gauge_callback("scalestain_storage_bytes_free", std::move(bytes_free));
}

}  // namespace scalestain
