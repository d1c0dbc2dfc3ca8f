#include "service/forward/forwarder.hpp"

#include "pipeline/base/error.hpp"
#include "service/common/log.hpp"
#include "service/common/metrics.hpp"

namespace scalestain {

Forwarder::Forwarder(Outbox& outbox, std::map<std::string, Destination> destinations, DaemonMetrics& metrics,
                     ForwarderOptions options)
    : outbox_(outbox), destinations_(std::move(destinations)), metrics_(metrics), options_(std::move(options)) {}

Forwarder::~Forwarder() { stop(); }

void Forwarder::start() {
    std::lock_guard lock(mutex_);
    if (thread_.joinable()) throw Error(ErrorCode::InvalidArgument, "outbox forwarder already started");
    stopping_ = false;
    thread_ = std::thread([this] { loop(); });
}

void Forwarder::stop() {
    std::thread thread;
    {
        std::lock_guard lock(mutex_);
        stopping_ = true;
        thread.swap(thread_);
    }
    wakeup_.notify_all();
    if (thread.joinable()) thread.join();
}

void Forwarder::wake() noexcept {
    try {
        std::lock_guard lock(mutex_);
        woken_ = true;
    } catch (...) {
        // The next poll picks the entries up.
    }
    wakeup_.notify_all();
}

void Forwarder::loop() {
    for (;;) {
        {
            std::lock_guard lock(mutex_);
            if (stopping_) return;
            woken_ = false;
        }
        bool busy = false;
        try {
            const ForwardPass pass = run_once(WallClock::now());
            // A full batch means more may be due right away.
            busy = pass.sent + pass.failed >= options_.batch_limit;
        } catch (const std::exception& e) {
            log_error("outbox_failed", {{"reason", e.what()}});
        }
        if (busy) continue;
        std::unique_lock lock(mutex_);
        wakeup_.wait_for(lock, options_.idle_poll, [this] { return stopping_ || woken_; });
    }
}

ForwardPass Forwarder::run_once(WallTime now) {
    ForwardPass pass;
    const std::vector<OutboxEntry> due = outbox_.due(now, options_.batch_limit);
    std::map<std::string, std::vector<OutboxEntry>> groups;
    for (const OutboxEntry& entry : due) groups[entry.destination].push_back(entry);
    for (const auto& [destination, entries] : groups) {
        {
            std::lock_guard lock(mutex_);
            if (stopping_) break;  // the rest stays leased and becomes due again after the lease
        }
        send_group(destination, entries, now, pass);
    }
    metrics_.outbox_depth.set(double(outbox_.depth()));
    return pass;
}

OutboxEntry Forwarder::record_failure(const OutboxEntry& entry, const std::string& reason, SendFailure failure,
                                      WallTime now, bool log_each) {
    const bool permanent = is_permanent(failure);
    const OutboxEntry after = outbox_.mark_failed(entry.id, reason, now, permanent);
    metrics_.send_failures.inc();
    const bool ended = after.state == OutboxState::Failed;
    if (ended) metrics_.outbox_failed.with({permanent ? to_string(failure) : "max_attempts"}).inc();
    if (!log_each) return after;
    const LogFields fields{{"destination", entry.destination},
                           {"sop", entry.sop_instance_uid},
                           {"reason", reason},
                           {"attempts", after.attempts},
                           {"state", to_string(after.state)},
                           {"next_attempt_ms", to_index_time(after.next_attempt_at)}};
    if (ended) log_error("send_failed", fields);
    else log_warn("send_failed", fields);
    return after;
}

void Forwarder::send_group(const std::string& destination, const std::vector<OutboxEntry>& entries, WallTime now,
                           ForwardPass& pass) {
    const auto configured = destinations_.find(destination);
    std::string group_failure;
    std::vector<SendResult> results;
    if (configured == destinations_.end()) {
        group_failure = "destination '" + destination + "' is not configured";
    } else {
        StoreScuConfig scu;
        scu.calling_ae = options_.calling_ae;
        scu.called_ae = configured->second.ae_title;
        scu.host = configured->second.host;
        scu.port = std::uint16_t(configured->second.port);
        scu.connect_timeout = options_.connect_timeout;
        scu.dimse_timeout = options_.dimse_timeout;
        scu.transfer_syntaxes = configured->second.transfer_syntaxes;
        scu.tls = configured->second.tls;
        scu.tls_config_key = destination_config_key(destination);
        scu.temp_directory = options_.temp_directory;
        std::vector<std::string> paths;
        paths.reserve(entries.size());
        for (const OutboxEntry& entry : entries) paths.push_back(entry.path);
        try {
            results = send_files(scu, paths);
        } catch (const Error& e) {
            // The peer is down or broke the association: no file's outcome is known, all are retried.
            group_failure = e.what();
        }
    }

    if (!group_failure.empty()) {
        // Transient: the association failed, so nothing is known about the files themselves.
        std::size_t ended = 0;
        OutboxEntry first;
        for (const OutboxEntry& entry : entries) {
            const OutboxEntry after = record_failure(entry, group_failure, SendFailure::Refused, now, false);
            if (&entry == &entries.front()) first = after;
            if (after.state == OutboxState::Failed) ++ended;
        }
        pass.failed += entries.size();
        const LogFields fields{
            {"destination", destination},      {"count", entries.size()},
            {"reason", group_failure},         {"attempts", first.attempts},
            {"state", to_string(first.state)}, {"next_attempt_ms", to_index_time(first.next_attempt_at)}};
        if (ended > 0) log_error("send_failed", fields);
        else log_warn("send_failed", fields);
        return;
    }
    for (std::size_t i = 0; i < entries.size(); ++i) {
        const OutboxEntry& entry = entries[i];
        const SendResult& result = results[i];
        if (result.ok) {
            outbox_.mark_sent(entry.id, now);
            ++pass.sent;
            log_info("send_ok", {{"destination", destination},
                                 {"sop", entry.sop_instance_uid},
                                 {"status", int(result.dimse_status)},
                                 {"syntax", result.transfer_syntax},
                                 {"transcoded", result.transcoded}});
        } else {
            record_failure(entry, result.message, result.failure, now, true);
            ++pass.failed;
        }
    }
}

}  // namespace scalestain
