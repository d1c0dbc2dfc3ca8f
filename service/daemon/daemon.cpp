#include "service/daemon/daemon.hpp"

#include <algorithm>

#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/signal_set.hpp>
#include <csignal>
#include <filesystem>
#include <unistd.h>

#include "pipeline/base/error.hpp"
#include "dicom/net/dicom_server.hpp"
#include "dicom/net/store_scu.hpp"
#include "service/dimse/dimse_services.hpp"
#include "service/forward/forwarder.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/jobs/instance_intake.hpp"
#include "service/store/instance_store.hpp"
#include "service/jobs/job_queue.hpp"
#include "service/http/forwarded.hpp"
#include "service/http/job_routes.hpp"
#include "service/dicomweb/dicomweb_routes.hpp"
#include "service/http/static_files.hpp"
#include "service/jobs/job_worker.hpp"
#include "service/common/audit.hpp"
#include "service/common/log.hpp"
#include "service/forward/outbox.hpp"
#include "service/jobs/processing_rules.hpp"
#include "service/jobs/scheduler.hpp"
#include "service/store/storage_layout.hpp"
#include "service/store/store_lock.hpp"

namespace scalestain {

// asio's signal_set turns the signal into a completion on its own io_context (a self-pipe inside), so no
// code runs in signal context.
struct Daemon::Signals {
    boost::asio::io_context ioc;
    boost::asio::signal_set set{ioc, SIGTERM, SIGINT};
    int received = 0;
};

std::string storage_unready_reason(const std::string& path, std::uint64_t min_free_bytes) {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (!fs::is_directory(path, ec)) return "storage folder " + path + " does not exist";
    if (::access(path.c_str(), W_OK | X_OK) != 0) return "storage folder " + path + " is not writable";
    const auto space = fs::space(path, ec);
    if (ec) return "cannot read free space of " + path + ": " + ec.message();
    if (space.available < min_free_bytes)
        return "storage folder " + path + " has " + std::to_string(space.available) + " bytes free, below " +
               std::to_string(min_free_bytes);
    return {};
}

std::string node_name(const NodeConfig& node) {
    if (!node.name.empty()) return node.name;
    char host[256] = {};
    if (::gethostname(host, sizeof host - 1) != 0 || !host[0]) return "localhost";
    return host;
}

Daemon::Daemon(Config config) : config_(std::move(config)), metrics_(registry_) {
    configure_log(config_.log.level, config_.log.format);
}

Daemon::~Daemon() { stop(); }

void Daemon::start() {
    if (started_) throw Error(ErrorCode::Internal, "daemon started twice");
    started_ = true;
    const std::string node = node_name(config_.node);
    set_log_node(node);
    log_info("starting", {{"version", SCALESTAIN_VERSION},
                          {"database", config_.database.url.empty() ? "sqlite" : config_.database.url},
                          {"ae_title", config_.dicom.ae_title},
                          {"dicom_port", config_.dicom.port},
                          {"storage", config_.storage.path},
                          {"workers", config_.jobs.workers},
                          {"destinations", config_.destinations.size()}});
    metrics_.registry
        .gauge_family("scalestain_node_info",
                      "This node: its name (node.name) and its index database (sqlite, postgresql)",
                      {"node", "database"})
        .with({node, config_.database.url.empty() ? "sqlite" : "postgresql"})
        .set(1);
    signals_ = std::make_unique<Signals>();
    configure_audit(config_.audit.path);
    open_storage();
    start_forwarding();
    start_processing();
    start_dicom();
    start_http();
}

void Daemon::open_storage() {
    const std::string& root = config_.storage.path;
    // Before recovery: recovery deletes temp files and requeues running jobs, which only the store's one
    // daemon may do.
    store_lock_ = std::make_unique<StoreLock>(root);
    // The index: SQLite under the root, or the PostgreSQL database of database.url. One that cannot be
    // reached fails the start here, before anything is served.
    const IndexLocation index(root, config_.database);
    store_ = std::make_unique<InstanceStore>(index, config_.storage.min_free_bytes);
    const RecoveryReport recovered = store_->recover(read_instance_meta);
    for (const std::string& path : recovered.unindexable) log_warn("store_unindexable", {{"path", path}});
    for (const std::string& sop : recovered.missing) log_warn("store_file_missing", {{"sop", sop}});
    catalog_ = std::make_unique<InstanceCatalog>(index);
    queue_ = std::make_unique<JobQueue>(index, config_.jobs.max_attempts, config_.jobs.max_interruptions);
    OutboxPolicy policy;
    policy.retry_initial = std::chrono::seconds(config_.outbox.retry_initial_seconds);
    policy.retry_max = std::chrono::seconds(config_.outbox.retry_max_seconds);
    policy.max_attempts = config_.outbox.max_attempts;
    outbox_ = std::make_unique<Outbox>(index, policy);
    const std::size_t jobs_requeued = queue_->recover_at_startup();
    const std::size_t sends_released = outbox_->recover_at_startup();
    log_info("store_recovered", {{"temp_files_removed", recovered.temp_files_removed},
                                 {"reindexed", recovered.reindexed.size()},
                                 {"unindexable", recovered.unindexable.size()},
                                 {"missing", recovered.missing.size()},
                                 {"jobs_requeued", jobs_requeued},
                                 {"sends_released", sends_released}});
    intake_ = std::make_unique<InstanceIntake>(*store_, *queue_, metrics_);

    const std::uint64_t min_free = config_.storage.min_free_bytes;
    readiness_.add("storage", [root, min_free] { return storage_unready_reason(root, min_free); });
    // Any read proves the index is open and answering; a failure throws and so fails the check.
    readiness_.add("index", [catalog = catalog_.get()] {
        catalog->conflict_count();
        return std::string();
    });
    metrics_.set_storage_probes([store = store_.get()] { return double(store->usage().used_bytes); },
                                [root] { return static_cast<double>(std::filesystem::space(root).available); });
    publish_job_counts(*queue_, metrics_);
    metrics_.outbox_depth.set(double(outbox_->depth()));
}

void Daemon::start_forwarding() {
    // The destinations' TLS files are loaded now, so that a broken one stops start-up, not its first send.
    for (const auto& [name, destination] : config_.destinations) {
        StoreScuConfig scu;
        scu.tls = destination.tls;
        scu.tls_config_key = destination_config_key(name);
        check_tls(scu);
    }
    ForwarderOptions f;
    f.calling_ae = config_.dicom.ae_title;
    f.connect_timeout = std::chrono::seconds(config_.dicom.timeout_seconds);
    forwarder_ = std::make_unique<Forwarder>(*outbox_, config_.destinations, metrics_, f);
    forwarder_->start();
}

void Daemon::start_processing() {
    JobWorkerOptions w;
    w.workers = config_.jobs.workers;
    w.threads_per_job = unsigned(config_.jobs.threads_per_job);
    w.defaults = config_.processing.defaults;
    w.strip_delay = std::chrono::milliseconds(config_.jobs.strip_delay_ms);
    w.incomplete_grace = std::chrono::seconds(config_.jobs.incomplete_grace_seconds);
    // An incomplete series is looked at again as often as a series is found stable, within 1..30 s.
    w.incomplete_recheck = std::chrono::seconds(std::clamp(config_.jobs.stable_seconds, 1, 30));
    for (const auto& [name, destination] : config_.destinations) w.destinations.push_back(name);
    w.fault_backoff = {std::chrono::seconds(config_.jobs.fault_retry_initial_seconds),
                       std::chrono::seconds(config_.jobs.fault_retry_max_seconds)};
    w.on_outbox_enqueued = [forwarder = forwarder_.get()] { forwarder->wake(); };
    workers_ = std::make_unique<JobWorkers>(*store_, *catalog_, *queue_, *outbox_, metrics_, std::move(w));
    workers_->start();
    readiness_.add("jobs", [workers = workers_.get()] { return workers->storage_faults().unready_reason(); });
    metrics_.storage_fault.set(0);

    SchedulerOptions s;
    s.stable = std::chrono::seconds(config_.jobs.stable_seconds);
    s.on_queued = [workers = workers_.get()] { workers->wake(); };
    scheduler_ = std::make_unique<Scheduler>(*catalog_, *queue_, metrics_, ProcessingRules(config_.processing), s);
    scheduler_->start();
}

void Daemon::start_dicom() {
    // The store's own temp folder: received files are renamed from there into place.
    const std::string temp = (std::filesystem::path(store_->root()) / kTempFolder).string();
    dimse_ =
        std::make_unique<DimseServices>(*intake_, metrics_, *catalog_, config_.destinations, config_.dicom.ae_title);
    dicom_ = std::make_unique<DicomServer>(dicom_server_config(config_.dicom, temp), dimse_->services());
    dicom_->start();
    readiness_.add("dicom", [dicom = dicom_.get()] {
        if (!dicom->bound_port()) return std::string("DICOM port is not bound");
        // Saturated: a new association would be rejected until a slot frees.
        const int handshakes = dicom->pending_handshakes(), active = dicom->active_associations();
        if (handshakes + active < dicom->max_associations()) return std::string();
        return "all " + std::to_string(dicom->max_associations()) + " DICOM association slots are in use (" +
               std::to_string(active) + " active, " + std::to_string(handshakes) + " awaiting A-ASSOCIATE-RQ)";
    });
    log_info("dicom_listening", {{"ae_title", config_.dicom.ae_title},
                                 {"bind", config_.dicom.bind},
                                 {"port", dicom_->bound_port()},
                                 {"tls", config_.dicom.tls.enabled()}});
}

void Daemon::start_http() {
    HttpRouter router;
    add_health_routes(router, readiness_, registry_);
    add_job_routes(router, *queue_, outbox_.get());
    DicomWebOptions web;
    web.cors_origins = config_.http.cors_origins;
    web.max_frames_per_request = std::size_t(config_.http.max_frames_per_request);
    web.max_concurrent_per_client = std::size_t(config_.http.max_concurrent_per_client);
    add_dicomweb_routes(router, *catalog_, store_.get(), intake_.get(), web);
    add_static_routes(router, "/viewer", config_.http.viewer_directory);
    router.set_forwarding(
        std::make_shared<const ForwardedPolicy>(config_.http.trusted_proxies, config_.http.public_url));
    if (config_.http.tokens_file.empty()) {
        log_warn("http_unauthenticated", {{"message",
                                           "http.tokens_file is not set: every HTTP endpoint, patient "
                                           "data included, answers without credentials"}});
    } else {
        std::vector<AccessToken> tokens = read_token_file(config_.http.tokens_file);
        log_info("http_tokens_loaded", {{"path", config_.http.tokens_file}, {"tokens", tokens.size()}});
        // An empty file (truncated, or no token added yet) locks every protected route: said at start-up, or
        // the 401s would look like the clients' fault.
        if (tokens.empty())
            log_warn("http_tokens_empty",
                     {{"path", config_.http.tokens_file},
                      {"message",
                       "the tokens file holds no token or certificate: every HTTP route that needs a credential "
                       "(DICOMweb, /metrics, the job API) refuses every request with 401; add one with "
                       "`scalestain token add`"}});
        access_gate_ = std::make_unique<AccessGate>(std::move(tokens), web.prefix, &metrics_.http_auth_failures,
                                                    config_.http.cors_origins);
        router.set_gate(access_gate_->as_router_gate());
    }
    HttpServerOptions options;
    options.bind = config_.http.bind;
    options.port = static_cast<unsigned short>(config_.http.port);
    // STOW-RS bodies (whole slides) are streamed to the store's temp folder, not held in memory; the
    // store's recovery removes what a crash left there.
    options.body_limits.push_back({"POST", web.prefix + "/studies", std::size_t(config_.http.max_stow_bytes),
                                   (std::filesystem::path(store_->root()) / kTempFolder).string()});
    options.tls = config_.http.tls;
    options.tls_failures = &metrics_.http_tls_failures;
    options.refused_requests = &metrics_.http_refused_requests;
    http_ = std::make_unique<HttpServer>(std::move(router), options);
    http_->start();
    log_info("http_listening", {{"bind", config_.http.bind}, {"port", http_->port()}, {"scheme", http_->scheme()}});
}

int Daemon::wait() {
    if (!signals_) throw Error(ErrorCode::Internal, "Daemon::wait before start");
    auto& s = *signals_;
    s.set.async_wait([&s](const boost::system::error_code& ec, int signal) {
        if (!ec) s.received = signal;
    });
    s.ioc.run();
    if (s.received) log_info("signal_received", {{"signal", s.received}});
    return s.received;
}

void Daemon::request_stop() {
    if (!signals_) return;
    auto* s = signals_.get();
    boost::asio::post(s->ioc, [s] {
        boost::system::error_code ignored;
        s->set.cancel(ignored);
    });
}

void Daemon::stop() {
    if (!started_ || stopped_) return;
    stopped_ = true;
    log_info("stopping");
    // While DICOM associations finish, no job is claimed and running conversions are checkpointed: the
    // drain must not start (or run to its end) a conversion that SIGTERM was meant to stop.
    if (workers_) workers_->begin_stop();
    if (dicom_) dicom_->stop();
    if (scheduler_) scheduler_->stop();
    if (workers_) workers_->stop();
    if (forwarder_) forwarder_->stop();
    if (http_) http_->stop();
    log_info("stopped");
}

unsigned short Daemon::http_port() const noexcept { return http_ ? http_->port() : 0; }
unsigned short Daemon::dicom_port() const noexcept { return dicom_ ? dicom_->bound_port() : 0; }

namespace {
template <class T>
T& started_part(const std::unique_ptr<T>& part, const char* name) {
    if (!part) throw Error(ErrorCode::Internal, std::string("the daemon's ") + name + " is used before start()");
    return *part;
}
}  // namespace

InstanceStore& Daemon::store() { return started_part(store_, "store"); }
InstanceCatalog& Daemon::catalog() { return started_part(catalog_, "catalog"); }
JobQueue& Daemon::queue() { return started_part(queue_, "job queue"); }
Outbox& Daemon::outbox() { return started_part(outbox_, "outbox"); }

}  // namespace scalestain
