// The Prometheus text exposition of a small registry, compared with hand-written text.
#include <gtest/gtest.h>

#include <stdexcept>
#include <thread>
#include <vector>

#include "pipeline/base/error.hpp"
#include "service/common/metrics.hpp"

using namespace scalestain;

namespace {

TEST(Metrics, RendersCountersGaugesAndLabelsExactly) {
    MetricsRegistry r;
    Counter& received = r.counter("demo_received_total", "Instances received");
    auto& refused = r.counter_family("demo_refused_total", "Refused, by reason", {"reason"});
    Gauge& active = r.gauge("demo_active", "Open \\ associations\nnow");
    received.inc();
    received.inc(2);
    refused.with({"disk_full"}).inc();
    refused.with({"bad \"ae\"\\\n"}).inc(3);
    active.set(5);
    active.dec(1.5);
    EXPECT_EQ(r.render(),
              "# HELP demo_received_total Instances received\n"
              "# TYPE demo_received_total counter\n"
              "demo_received_total 3\n"
              "# HELP demo_refused_total Refused, by reason\n"
              "# TYPE demo_refused_total counter\n"
              "demo_refused_total{reason=\"bad \\\"ae\\\"\\\\\\n\"} 3\n"
              "demo_refused_total{reason=\"disk_full\"} 1\n"
              "# HELP demo_active Open \\\\ associations\\nnow\n"
              "# TYPE demo_active gauge\n"
              "demo_active 3.5\n");
}

TEST(Metrics, HistogramBucketsAreCumulativeWithInf) {
    MetricsRegistry r;
    Histogram& h = r.histogram("demo_seconds", "Durations", {0.5, 1, 10});
    for (const double v : {0.25, 0.5, 0.75, 3.0, 42.0}) h.observe(v);
    EXPECT_EQ(r.render(),
              "# HELP demo_seconds Durations\n"
              "# TYPE demo_seconds histogram\n"
              "demo_seconds_bucket{le=\"0.5\"} 2\n"
              "demo_seconds_bucket{le=\"1\"} 3\n"
              "demo_seconds_bucket{le=\"10\"} 4\n"
              "demo_seconds_bucket{le=\"+Inf\"} 5\n"
              "demo_seconds_sum 46.5\n"
              "demo_seconds_count 5\n");
}

TEST(Metrics, CallbackGaugesAreComputedAtRenderAndFailingOnesLeftOut) {
    MetricsRegistry r;
    double free_bytes = 1e12;
    r.callback_gauge("demo_free_bytes", "Free", [&] { return free_bytes; });
    r.callback_gauge("demo_broken", "Broken", []() -> double { throw std::runtime_error("no disk"); });
    r.callback_gauge("demo_unset", "Not set yet");
    EXPECT_EQ(r.render(),
              "# HELP demo_free_bytes Free\n# TYPE demo_free_bytes gauge\ndemo_free_bytes 1000000000000\n"
              "# HELP demo_broken Broken\n# TYPE demo_broken gauge\n");
    free_bytes = 7;
    r.set_gauge_callback("demo_unset", [] { return 0.25; });
    EXPECT_EQ(r.render(),
              "# HELP demo_free_bytes Free\n# TYPE demo_free_bytes gauge\ndemo_free_bytes 7\n"
              "# HELP demo_broken Broken\n# TYPE demo_broken gauge\n"
              "# HELP demo_unset Not set yet\n# TYPE demo_unset gauge\ndemo_unset 0.25\n");
    EXPECT_THROW(r.set_gauge_callback("demo_nothing", [] { return 1.0; }), Error);
}

TEST(Metrics, BadNamesLabelsAndDuplicatesThrow) {
    MetricsRegistry r;
    r.counter("ok_total", "x");
    EXPECT_THROW(r.counter("ok_total", "again"), Error);
    EXPECT_THROW(r.counter("9bad", "x"), Error);
    EXPECT_THROW(r.counter("bad-name", "x"), Error);
    EXPECT_THROW(r.counter_family("l_total", "x", {"le"}), Error);
    EXPECT_THROW(r.counter_family("m_total", "x", {"__x"}), Error);
    EXPECT_THROW(r.histogram("h", "x", {1, 1}), Error);
    auto& family = r.gauge_family("g", "x", {"a", "b"});
    EXPECT_THROW(family.with({"only one"}), Error);
    // Failed registrations took no name.
    EXPECT_NO_THROW(r.histogram("h", "x", {1, 2}));
}

TEST(Metrics, ConcurrentIncrementsAreAllCounted) {
    MetricsRegistry r;
    Counter& c = r.counter("c_total", "x");
    Histogram& h = r.histogram("h_seconds", "x", {1});
    auto& family = r.counter_family("f_total", "x", {"t"});
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
        threads.emplace_back([&, t] {
            for (int i = 0; i < 10000; ++i) {
                c.inc();
                h.observe(i % 2 ? 0.5 : 2.0);
                family.with({std::to_string(t % 2)}).inc();
            }
        });
    for (auto& th : threads) th.join();
    EXPECT_EQ(c.value(), 40000);
    EXPECT_EQ(h.count(), 40000u);
    EXPECT_EQ(h.cumulative_counts(), (std::vector<std::uint64_t>{20000, 40000}));
    EXPECT_EQ(family.with({"0"}).value(), 20000);
}

TEST(Metrics, DaemonMetricsRegisterTheDocumentedNames) {
    MetricsRegistry r;
    DaemonMetrics m(r);
    m.instances_refused.with({"disk_full"}).inc();
    m.jobs.with({"queued"}).set(2);
    m.job_duration.observe(12);
    m.set_storage_probes([] { return 10.0; }, [] { return 20.0; });
    const std::string text = r.render();
    for (const char* line :
         {"scalestain_instances_received_total 0\n", "scalestain_bytes_received_total 0\n",
          "scalestain_instances_refused_total{reason=\"disk_full\"} 1\n", "scalestain_associations_active 0\n",
          "scalestain_jobs{state=\"queued\"} 2\n", "scalestain_job_duration_seconds_bucket{le=\"15\"} 1\n",
          "scalestain_job_duration_seconds_bucket{le=\"5\"} 0\n", "scalestain_megapixels_processed_total 0\n",
          "scalestain_outbox_depth 0\n", "scalestain_send_failures_total 0\n", "scalestain_storage_bytes_used 10\n",
          "scalestain_storage_bytes_free 20\n", "# TYPE scalestain_job_duration_seconds histogram\n"})
        EXPECT_NE(text.find(line), std::string::npos) << "missing: " << line << "in\n" << text;
}

}  // namespace
