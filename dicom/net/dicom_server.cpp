#include "dicom/net/dicom_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <list>
#include <mutex>
#include <optional>
#include <thread>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmnet/assoc.h>
#include <dcmtk/dcmnet/dcmlayer.h>
#include <dcmtk/dcmnet/dcmtrans.h>
#include <dcmtk/dcmnet/dul.h>
#include <dcmtk/dcmnet/scpcfg.h>

#include "dicom/net/detail/association_scp.hpp"
#include "dicom/net/detail/tls_layer.hpp"
#include "dicom/core/dcmtk_util.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

// The largest PDU DCMTK accepts: fewer round trips for multi-gigabyte slides.
constexpr Uint32 kMaxReceivePdu = ASC_MAXIMUMPDUSIZE;
constexpr std::size_t kMaxAeTitle = 16;

const std::vector<std::string> kUncompressed = {"1.2.840.10008.1.2.1", "1.2.840.10008.1.2"};

OFList<OFString> uid_list(const std::vector<std::string>& uids) {
    OFList<OFString> list;
    for (const std::string& uid : uids) list.push_back(uid.c_str());
    return list;
}

// The IPv4 address `text` names, or nullopt when it is no dotted-quad literal.
std::optional<in_addr> ipv4_address(const std::string& text) {
    in_addr address{};
    if (::inet_pton(AF_INET, text.c_str(), &address) != 1) return std::nullopt;
    return address;
}

// The listening socket, non-blocking so that the accept loop never waits in accept(). DCMTK 3.6.7 only
// listens on every interface (and not at all on port 0), so the server listens itself and hands each
// accepted connection to DCMTK (ConnectionHandoff).
int listen_on(const DicomServerConfig& config, std::uint16_t& bound) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) throw Error(ErrorCode::Io, "cannot create the DICOM listening socket");
    const int reuse = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &reuse, sizeof(reuse));
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr = *ipv4_address(config.bind_address);
    address.sin_port = htons(config.port);
    socklen_t length = sizeof(address);
    if (::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0 || ::listen(fd, SOMAXCONN) != 0 ||
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
        const std::string why = std::strerror(errno);
        ::close(fd);
        throw Error(ErrorCode::Io,
                    "cannot listen on DICOM " + config.bind_address + ":" + std::to_string(config.port) + ": " + why);
    }
    bound = ntohs(address.sin_port);
    return fd;
}

void set_receive_timeout(int fd, std::chrono::seconds timeout) {
    timeval value{};
    value.tv_sec = timeout.count();
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &value, sizeof(value));
}

// A-ASSOCIATE-RJ (PS3.8 9.3.4): rejected-transient, by the service provider (presentation related),
// local limit exceeded. Written straight to a connection over the limit, before its request is read.
constexpr unsigned char kLimitRejectPdu[] = {0x03, 0, 0, 0, 0, 4, 0, 2, 3, 2};

// How long a connection refused over the limit is read and discarded after the A-ASSOCIATE-RJ before it
// is closed: closing with its request unread would reset the connection, and the peer might lose the RJ.
// At most kMaxLingering at a time (a flood is closed at once; its peers may then miss the RJ).
constexpr auto kRejectLinger = std::chrono::seconds(2);
constexpr std::size_t kMaxLingering = 64;

// How often the accept loop looks at the stop flag, the handshake deadlines and lingering rejections.
constexpr int kAcceptPollMilliseconds = 200;

// DCMTK reads an association request only from a connection it accepted itself, or from the one socket
// in the global dcmExternalSocketHandle (the inetd mode of storescp). A worker thread sets that global to
// its connection under `mutex`, and DCMTK reads it before anything that can block; the first thing after
// that, creating the transport connection, is HandoffLayer::createConnection below, which clears it and
// unlocks on the same thread. So each handshake waits for its own peer only, and the mutex is held just for
// a few system calls.
struct ConnectionHandoff {
    std::mutex mutex;
    static thread_local std::unique_lock<std::mutex>* held;  // the worker's lock while the global is its socket

    static void release() {
        if (held == nullptr || !held->owns_lock()) return;
        dcmExternalSocketHandle.set(DCMNET_INVALID_SOCKET);
        held->unlock();
    }
};
thread_local std::unique_lock<std::mutex>* ConnectionHandoff::held = nullptr;

// The transport layer of the server's network: `transport`'s (plain TCP as DCMTK's own, or its TLS layer),
// plus the handoff release and the receive timeout. DCMTK reads PDU bodies with blocking reads bounded only
// by the socket's SO_RCVTIMEO (dcmSocketReceiveTimeout, 60 s by default), so a peer stalled mid-PDU would
// outlast dimse_timeout. The TLS handshake runs after createConnection, on the worker's thread with the
// handoff released, bounded by the worker's deadline like the A-ASSOCIATE-RQ that follows it.
class HandoffLayer : public DcmTransportLayer {
public:
    HandoffLayer(std::unique_ptr<DcmTransportLayer> transport, std::chrono::seconds receive_timeout)
        : transport_(std::move(transport)), receive_timeout_(receive_timeout) {}

    DcmTransportConnection* createConnection(DcmNativeSocketType socket, OFBool secure) override {
        ConnectionHandoff::release();
        DcmTransportConnection* connection = transport_->createConnection(socket, secure);
        if (connection != nullptr) set_receive_timeout(socket, receive_timeout_);
        return connection;
    }

private:
    std::unique_ptr<DcmTransportLayer> transport_;
    std::chrono::seconds receive_timeout_;
};

void reject(T_ASC_Association* assoc, T_ASC_RejectParametersResult result, T_ASC_RejectParametersSource source,
            T_ASC_RejectParametersReason reason) {
    T_ASC_RejectParameters parameters{result, source, reason};
    ASC_rejectAssociation(assoc, &parameters);
    ASC_dropSCPAssociation(assoc);
    ASC_destroyAssociation(&assoc);
}

}  // namespace

std::vector<std::string> default_storage_transfer_syntaxes() {
    return {
        "1.2.840.10008.1.2.1",     // Explicit VR Little Endian
        "1.2.840.10008.1.2.4.50",  // JPEG Baseline (Process 1)
        "1.2.840.10008.1.2.4.51",  // JPEG Extended (Process 2 & 4)
        "1.2.840.10008.1.2.4.90",  // JPEG 2000 (lossless only)
        "1.2.840.10008.1.2.4.91",  // JPEG 2000
        "1.2.840.10008.1.2.4.80",  // JPEG-LS lossless
        "1.2.840.10008.1.2.4.81",  // JPEG-LS near-lossless
        "1.2.840.10008.1.2.5",     // RLE Lossless
        "1.2.840.10008.1.2.1.99",  // Deflated Explicit VR Little Endian
        "1.2.840.10008.1.2",       // Implicit VR Little Endian
    };
}

// The server runs its own accept loop and one DcmThreadSCP (AssociationScp) per association rather than
// DCMTK's DcmSCPPool, which would otherwise do the same:
// - DcmSCPPool reads every A-ASSOCIATE-RQ on its listening thread, one after another, so a peer that
//   sends part of a request (or nothing) holds up every other; here each is read on its own thread;
// - DcmSCPPool constructs its workers itself (DcmSCPPool<SCP>::SCPWorker derives from SCP and is default
//   constructed), so each association's AssociationInfo, the services and the file counter could only
//   reach it through globals;
// - it rejects surplus associations itself, so the rejection (and the calling/called AE checks done here
//   before negotiation) could not be reported through the AssociationObserver and metrics;
// - stop() here ends a stuck association by shutting down a duplicate of its socket after stop_grace;
//   DcmSCPPool's stopAfterCurrentAssociations() only lets running associations finish, it has no way to
//   end one from another thread;
// - DCMTK 3.6.7 listens on every interface only, and not at all on port 0.
// Receiving C-STORE bit-preserving straight to a file with per-instance disk-full handling is done inside
// the DcmThreadSCP (store_scp.cpp) and would be the same under either.
struct DicomServer::Impl {
    using Clock = std::chrono::steady_clock;

    // One accepted connection, from its acceptance to the end of its association.
    struct Worker {
        std::thread thread;
        int socket = -1;        // duplicate of the connection's: shutting it down ends the connection
        bool handshake = true;  // the A-ASSOCIATE-RQ is still awaited
        bool timed_out = false;
        Clock::time_point deadline;
        bool done = false;
    };

    // A connection refused over the limit, read and discarded until the peer closes or `until`.
    struct Lingering {
        int socket;
        Clock::time_point until;
    };

    DicomServerConfig config;
    DicomServices services;
    DcmSharedSCPConfig scp_config;
    T_ASC_Network* network = nullptr;
    std::unique_ptr<HandoffLayer> layer;
    ConnectionHandoff handoff;
    int listen_socket = -1;
    std::uint16_t port = 0;
    std::thread acceptor;
    std::atomic<bool> stopping{false};
    std::atomic<std::uint64_t> next_id{0};
    std::atomic<std::uint64_t> file_counter{0};
    std::vector<Lingering> lingering;  // the accept loop's only

    mutable std::mutex mutex;
    std::condition_variable worker_done;
    std::list<Worker> workers;  // std::list: a Worker's address stays valid while it runs
    int handshakes = 0;
    int active = 0;

    Impl(DicomServerConfig c, DicomServices s) : config(std::move(c)), services(s) {}

    void configure() {
        DcmSCPConfig& cfg = *scp_config.operator->();
        cfg.setAETitle(config.ae_title.c_str());
        cfg.setMaxReceivePDULength(kMaxReceivePdu);
        cfg.setACSETimeout(Uint32(config.acse_timeout.count()));
        cfg.setDIMSEBlockingMode(DIMSE_NONBLOCKING);
        cfg.setDIMSETimeout(Uint32(config.dimse_timeout.count()));
        cfg.setHostLookupEnabled(OFFalse);
        dcmtk::check(cfg.addPresentationContext(kVerificationSopClass, uid_list(kUncompressed)),
                     "configuring the Verification SOP class", ErrorCode::InvalidArgument);
        // C-GET sends its instances back on the requesting association, in storage contexts the peer
        // proposes with the SCP role for itself; plain senders propose no role and are accepted as before.
        const bool retrieve = services.retrieve != nullptr;
        if (retrieve) cfg.setAlwaysAcceptDefaultRole(OFTrue);
        for (const std::string& sop_class :
             services.store || retrieve ? config.storage_sop_classes : std::vector<std::string>{}) {
            dcmtk::check(cfg.addPresentationContext(sop_class.c_str(), uid_list(config.storage_transfer_syntaxes),
                                                    retrieve ? ASC_SC_ROLE_SCUSCP : ASC_SC_ROLE_DEFAULT),
                         "configuring storage SOP class " + sop_class, ErrorCode::InvalidArgument);
        }
        if (services.find) {
            dcmtk::check(cfg.addPresentationContext(kStudyRootFindSopClass, uid_list(kUncompressed)),
                         "configuring Study Root C-FIND", ErrorCode::InvalidArgument);
        }
        if (retrieve) {
            dcmtk::check(cfg.addPresentationContext(kStudyRootMoveSopClass, uid_list(kUncompressed)),
                         "configuring Study Root C-MOVE", ErrorCode::InvalidArgument);
            dcmtk::check(cfg.addPresentationContext(kStudyRootGetSopClass, uid_list(kUncompressed)),
                         "configuring Study Root C-GET", ErrorCode::InvalidArgument);
        }
    }

    // Opens the listening socket and a DCMTK acceptor network that takes its connections from the handoff.
    void open_network() {
        // The TLS files are read first: a broken one stops start() before the port is opened.
        std::unique_ptr<DcmTransportLayer> transport =
            config.tls.enabled() ? make_tls_layer(config.tls, TlsRole::Server, config.tls_config_key)
                                 : std::make_unique<DcmTransportLayer>();
        std::uint16_t bound = 0;
        const int fd = listen_on(config, bound);
        // The handshake deadline is the server's own (expire_handshakes()); DCMTK's wait for the first PDU
        // is set beyond it so that a silent peer always ends the same way.
        const int dul_timeout = int(config.association_timeout.count()) + 5;
        T_ASC_Network* created = nullptr;
        OFCondition cond;
        {
            // With an external socket set, DCMTK creates an acceptor network without a listening socket.
            std::lock_guard lock(handoff.mutex);
            dcmExternalSocketHandle.set(fd);
            cond = ASC_initializeNetwork(NET_ACCEPTOR, int(bound), dul_timeout, &created);
            dcmExternalSocketHandle.set(DCMNET_INVALID_SOCKET);
        }
        if (cond.bad()) {
            ::close(fd);
            throw Error(ErrorCode::Io, std::string("cannot set up the DICOM network: ") + cond.text());
        }
        layer = std::make_unique<HandoffLayer>(std::move(transport), config.dimse_timeout);
        ASC_setTransportLayer(created, layer.get(), 0);
        // Reverse lookups of peers would run while the handoff is held; peers are logged by address.
        dcmDisableGethostbyaddr.set(OFTrue);
        network = created;
        listen_socket = fd;
        port = bound;
    }

    // Why the association request must be rejected before negotiation, or "" to serve it.
    std::string refusal_reason(const AssociationInfo& info, T_ASC_RejectParametersResult& result,
                               T_ASC_RejectParametersSource& source, T_ASC_RejectParametersReason& reason) const {
        if (info.called_ae != config.ae_title) {
            result = ASC_RESULT_REJECTEDPERMANENT;
            source = ASC_SOURCE_SERVICEUSER;
            reason = ASC_REASON_SU_CALLEDAETITLENOTRECOGNIZED;
            return "called AE title '" + info.called_ae + "' is not " + config.ae_title;
        }
        const auto& allowed = config.allowed_calling_aes;
        if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), info.calling_ae) == allowed.end()) {
            result = ASC_RESULT_REJECTEDPERMANENT;
            source = ASC_SOURCE_SERVICEUSER;
            reason = ASC_REASON_SU_CALLINGAETITLENOTRECOGNIZED;
            return "calling AE title '" + info.calling_ae + "' is not allowed";
        }
        return {};
    }

    void accept_loop() {
        while (!stopping.load()) {
            reap_finished();
            expire_handshakes();
            drain_lingering();
            pollfd listening{listen_socket, POLLIN, 0};
            if (::poll(&listening, 1, kAcceptPollMilliseconds) <= 0) continue;
            for (;;) {
                sockaddr_in peer{};
                socklen_t length = sizeof(peer);
                const int fd = ::accept4(listen_socket, reinterpret_cast<sockaddr*>(&peer), &length, SOCK_CLOEXEC);
                if (fd < 0) break;  // EAGAIN: none left; other errors: the peer is gone already
                char text[INET_ADDRSTRLEN] = {};
                ::inet_ntop(AF_INET, &peer.sin_addr, text, sizeof(text));
                AssociationInfo info;
                info.id = ++next_id;
                info.peer_address = text;
                admit(fd, std::move(info));
            }
        }
    }

    // Gives the connection a slot and a worker, or refuses it at once when all slots are taken.
    void admit(int fd, AssociationInfo info) {
        std::unique_lock lock(mutex);
        const int in_use = handshakes + active;
        if (in_use >= config.max_associations) {
            lock.unlock();
            ::send(fd, kLimitRejectPdu, sizeof(kLimitRejectPdu), MSG_NOSIGNAL | MSG_DONTWAIT);
            ::shutdown(fd, SHUT_WR);
            ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
            if (lingering.size() < kMaxLingering) lingering.push_back({fd, Clock::now() + kRejectLinger});
            else ::close(fd);
            if (services.observer)
                services.observer->on_association_rejected(info, "too many associations (" + std::to_string(in_use) +
                                                                     " of " + std::to_string(config.max_associations) +
                                                                     ")");
            return;
        }
        ++handshakes;
        Worker& worker = workers.emplace_back();
        worker.socket = ::dup(fd);
        worker.deadline = Clock::now() + config.association_timeout;
        lock.unlock();
        if (services.observer) services.observer->on_handshake_started(info);
        worker.thread = std::thread([this, &worker, fd, info = std::move(info)]() mutable { run(worker, fd, info); });
    }

    // The worker of one connection: its handshake, then its association.
    void run(Worker& worker, int fd, AssociationInfo& info) {
        bool counted_active = false;
        std::string failure;
        try {
            HandshakeEnd end = HandshakeEnd::Received;
            T_ASC_Association* assoc = receive_request(fd, failure, end);
            {
                std::lock_guard lock(mutex);
                worker.handshake = false;
                --handshakes;
                counted_active = assoc != nullptr;
                if (counted_active) ++active;
                if (worker.timed_out) end = HandshakeEnd::TimedOut;
            }
            if (end == HandshakeEnd::TimedOut)
                failure = "no A-ASSOCIATE-RQ within " + std::to_string(config.association_timeout.count()) + " s";
            if (services.observer) services.observer->on_handshake_ended(info, end, failure);
            failure.clear();
            if (assoc) serve(assoc, info);
        } catch (const std::exception& e) {
            failure = e.what();
        } catch (...) {
            failure = "unknown exception";
        }
        if (!failure.empty() && services.observer) {
            // An observer callback or DCMTK threw outside a DIMSE operation: the association is gone.
            try {
                services.observer->on_association_failed(info, failure);
            } catch (...) {
                // Nobody is left to tell; the worker must still be accounted for below.
            }
        }
        std::lock_guard done_lock(mutex);
        if (worker.handshake) --handshakes;
        if (counted_active) --active;
        worker.handshake = false;
        worker.done = true;
        worker_done.notify_all();
    }

    // Reads the A-ASSOCIATE-RQ of connection `fd` (owned from here on) after its TLS handshake when the
    // port speaks TLS, or returns null with `failure` and `end` saying why.
    T_ASC_Association* receive_request(int fd, std::string& failure, HandshakeEnd& end) {
        T_ASC_Association* assoc = nullptr;
        OFCondition cond;
        {
            std::unique_lock lock(handoff.mutex);
            ConnectionHandoff::held = &lock;
            dcmExternalSocketHandle.set(fd);
            cond = ASC_receiveAssociation(network, &assoc, kMaxReceivePdu, nullptr, nullptr, config.tls.enabled());
            const bool handed = !lock.owns_lock();
            ConnectionHandoff::release();  // DCMTK failed before taking the socket
            ConnectionHandoff::held = nullptr;
            if (!handed) ::close(fd);  // otherwise DCMTK's connection closes it
        }
        if (cond.good()) return assoc;
        // A plain peer on the TLS port fails here too: its A-ASSOCIATE-RQ is no TLS ClientHello.
        end = is_tls_condition(cond) ? HandshakeEnd::TlsFailed : HandshakeEnd::Failed;
        failure = end == HandshakeEnd::TlsFailed ? std::string("TLS handshake failed: ") + cond.text() : cond.text();
        if (assoc) {
            ASC_dropSCPAssociation(assoc);
            ASC_destroyAssociation(&assoc);
        }
        return nullptr;
    }

    void serve(T_ASC_Association* assoc, AssociationInfo& info) {
        info.calling_ae = assoc->params->DULparams.callingAPTitle;
        info.called_ae = assoc->params->DULparams.calledAPTitle;
        T_ASC_RejectParametersResult result{};
        T_ASC_RejectParametersSource source{};
        T_ASC_RejectParametersReason reason{};
        const std::string refusal = refusal_reason(info, result, source, reason);
        if (!refusal.empty()) {
            reject(assoc, result, source, reason);
            if (services.observer) services.observer->on_association_rejected(info, refusal);
            return;
        }
        AssociationScp scp(config, services, info, file_counter);
        scp.setSharedConfig(scp_config);
        scp.serve(assoc);
    }

    // Closes the connections whose A-ASSOCIATE-RQ did not arrive in time; their workers then fail.
    void expire_handshakes() {
        const auto now = Clock::now();
        std::lock_guard lock(mutex);
        for (Worker& worker : workers) {
            if (!worker.handshake || worker.timed_out || now < worker.deadline) continue;
            worker.timed_out = true;
            if (worker.socket >= 0) ::shutdown(worker.socket, SHUT_RDWR);
        }
    }

    void drain_lingering() {
        const auto now = Clock::now();
        std::erase_if(lingering, [now](const Lingering& l) {
            char discard[4096];
            ssize_t n = 0;
            while ((n = ::recv(l.socket, discard, sizeof(discard), 0)) > 0) {}
            const bool finished = n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) || now >= l.until;
            if (finished) ::close(l.socket);
            return finished;
        });
    }

    void reap_finished() {
        std::list<Worker> finished;
        {
            std::lock_guard lock(mutex);
            for (auto it = workers.begin(); it != workers.end();) {
                auto next = std::next(it);
                if (it->done) finished.splice(finished.end(), workers, it);
                it = next;
            }
        }
        for (Worker& worker : finished) {
            worker.thread.join();
            if (worker.socket >= 0) ::close(worker.socket);
        }
    }

    void stop() {
        if (!acceptor.joinable()) return;
        stopping = true;
        acceptor.join();
        ::close(listen_socket);
        listen_socket = -1;
        for (const Lingering& l : lingering) ::close(l.socket);
        lingering.clear();
        {
            std::unique_lock lock(mutex);
            // Pending handshakes have nothing to finish.
            for (Worker& worker : workers)
                if (worker.handshake && worker.socket >= 0) ::shutdown(worker.socket, SHUT_RDWR);
            worker_done.wait_for(lock, config.stop_grace, [this] { return active == 0 && handshakes == 0; });
            for (Worker& worker : workers)
                if (!worker.done && worker.socket >= 0) ::shutdown(worker.socket, SHUT_RDWR);
        }
        std::list<Worker> remaining;
        {
            std::lock_guard lock(mutex);
            remaining.swap(workers);
        }
        for (Worker& worker : remaining) {
            worker.thread.join();
            if (worker.socket >= 0) ::close(worker.socket);
        }
        ASC_dropNetwork(&network);
        network = nullptr;
        layer.reset();
    }
};

DicomServer::DicomServer(DicomServerConfig config, DicomServices services)
    : impl_(std::make_unique<Impl>(std::move(config), services)) {
    const DicomServerConfig& c = impl_->config;
    if (c.ae_title.empty() || c.ae_title.size() > kMaxAeTitle)
        throw Error(ErrorCode::InvalidArgument, "DICOM AE title '" + c.ae_title + "' must have 1 to 16 characters");
    if (c.max_associations < 1)
        throw Error(ErrorCode::InvalidArgument,
                    "max_associations must be at least 1, not " + std::to_string(c.max_associations));
    if (!ipv4_address(c.bind_address))
        throw Error(ErrorCode::InvalidArgument, "DICOM bind address '" + c.bind_address + "' is no IPv4 address");
    std::error_code ec;
    if (!std::filesystem::is_directory(c.temp_directory, ec))
        throw Error(ErrorCode::InvalidArgument, "temp_directory '" + c.temp_directory + "' is not a folder");
}

DicomServer::~DicomServer() { stop(); }

void DicomServer::start() {
    Impl& s = *impl_;
    if (s.acceptor.joinable()) throw Error(ErrorCode::InvalidArgument, "DICOM server already started");
    dcmtk::init_once();
    s.configure();
    s.open_network();
    s.stopping = false;
    s.acceptor = std::thread([&s] { s.accept_loop(); });
}

void DicomServer::stop() { impl_->stop(); }

std::uint16_t DicomServer::bound_port() const { return impl_->port; }

int DicomServer::active_associations() const {
    std::lock_guard lock(impl_->mutex);
    return impl_->active;
}

int DicomServer::pending_handshakes() const {
    std::lock_guard lock(impl_->mutex);
    return impl_->handshakes;
}

int DicomServer::max_associations() const { return impl_->config.max_associations; }

}  // namespace scalestain
