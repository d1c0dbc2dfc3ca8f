// scalestaind's wiring: owns the configuration, the metrics, the readiness checks, the store and its
// index (catalog, job queue, outbox), the forwarder, the job workers and scheduler, the DICOM port (C-STORE
// into the store, Q/R over it) and the HTTP endpoint, and waits for SIGTERM/SIGINT.
//
// start() brings them up in dependency order: the store is locked (store_lock.hpp: a second daemon on the
// same storage.path stops here) and its index opened and recovered first (so nothing is served from a
// half-written state), then the outbox forwarder, the workers and the scheduler, then the
// DICOM port (instances arriving from here on have somewhere to go), then HTTP. stop() first tells the
// workers to claim no job and checkpoint running conversions back to queued (at their next strip), then
// takes the parts down in the reverse order of what depends on what: DICOM (no new instances; running
// associations finish), the scheduler, the workers (joined), the forwarder, then HTTP.
#pragma once

#include <atomic>
#include <memory>

#include "service/daemon/config.hpp"
#include "service/http/health_routes.hpp"
#include "service/http/access_policy.hpp"
#include "service/http/http_server.hpp"
#include "service/common/metrics.hpp"

namespace scalestain {

class InstanceStore;
class InstanceCatalog;
class JobQueue;
class Outbox;
class InstanceIntake;
class JobWorkers;
class Scheduler;
class DicomServer;
class DimseServices;
class Forwarder;
class StoreLock;

class Daemon {
public:
    // Applies config.log to the process log. Does not touch the network or the disk yet.
    explicit Daemon(Config config);
    ~Daemon();  // stop()
    Daemon(const Daemon&) = delete;
    Daemon& operator=(const Daemon&) = delete;

    // Logs event=starting, installs the SIGTERM/SIGINT handling, locks, opens and recovers the store (event=
    // store_recovered), starts the workers and the scheduler, the DICOM port (event=dicom_listening) and
    // HTTP (event=http_listening). Throws Error(Io) when a port cannot be bound or the storage cannot be
    // opened, Error(Unavailable) naming the holder's PID and the lock file when another process has the
    // store, Error(InvalidArgument) for a bad http.bind, and what opening the index throws. Call once; a
    // throw leaves a daemon that stop() takes down.
    void start();
    // Blocks until SIGTERM or SIGINT arrives or request_stop() is called; returns the signal number, or 0
    // for request_stop(). Call from one thread, after start().
    int wait();
    // Makes wait() return. Thread-safe.
    void request_stop();
    // Logs event=stopping, stops everything (see the file comment) and logs event=stopped. Idempotent.
    void stop();

    // 0 before start().
    unsigned short http_port() const noexcept;
    unsigned short dicom_port() const noexcept;

    const Config& config() const noexcept { return config_; }
    DaemonMetrics& metrics() noexcept { return metrics_; }
    ReadinessChecks& readiness() noexcept { return readiness_; }
    // The parts, for code that hooks into the daemon (forwarding, query/retrieve). Valid once start()
    // has opened the store; each is thread-safe.
    InstanceStore& store();
    InstanceCatalog& catalog();
    JobQueue& queue();
    Outbox& outbox();

private:
    struct Signals;

    void open_storage();
    void start_forwarding();
    void start_processing();
    void start_dicom();
    void start_http();

    Config config_;
    MetricsRegistry registry_;
    DaemonMetrics metrics_;
    ReadinessChecks readiness_;
    std::unique_ptr<Signals> signals_;
    std::unique_ptr<StoreLock> store_lock_;  // released last, after everything that uses the store
    std::unique_ptr<InstanceStore> store_;
    std::unique_ptr<InstanceCatalog> catalog_;
    std::unique_ptr<JobQueue> queue_;
    std::unique_ptr<Outbox> outbox_;
    std::unique_ptr<InstanceIntake> intake_;
    std::unique_ptr<Forwarder> forwarder_;
    std::unique_ptr<JobWorkers> workers_;
    std::unique_ptr<Scheduler> scheduler_;
    std::unique_ptr<DimseServices> dimse_;  // before the server, which is destroyed first
    std::unique_ptr<DicomServer> dicom_;
    std::unique_ptr<AccessGate> access_gate_;  // before the server, whose router calls it
    std::unique_ptr<HttpServer> http_;
    bool started_ = false;
    bool stopped_ = false;
};

// Why the storage folder cannot take instances ("" when it can): missing, not a writable folder, or less
// free space than min_free_bytes. Thread-safe.
std::string storage_unready_reason(const std::string& path, std::uint64_t min_free_bytes);

// The node's name: node.name, or the host name when that is empty. Thread-safe.
std::string node_name(const NodeConfig& node);

}  // namespace scalestain
