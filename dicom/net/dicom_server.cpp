#include "dicom/net/dicom_server.hpp"

#include <sys/socket.h>
#include <netinet/in.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <list>
#include <mutex>
#include <thread>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmnet/assoc.h>
#include <dcmtk/dcmnet/dcmtrans.h>
#include <dcmtk/dcmnet/dulstruc.h>
#include <dcmtk/dcmnet/scpcfg.h>

#include "dicom/net/detail/association_scp.hpp"
#include "dicom/core/dcmtk_util.hpp"
#include "pipeline/error.hpp"

namespace scalestain {
namespace {

// How long the accept loop waits for a connection before looking at the stop flag again.
constexpr int kAcceptPollSeconds = 1;
// The largest PDU DCMTK accepts: fewer round trips for multi-gigabyte slides.
constexpr Uint32 kMaxReceivePdu = ASC_MAXIMUMPDUSIZE;
constexpr std::size_t kMaxAeTitle = 16;

const std::vector<std::string> kUncompressed = {"1.2.840.10008.1.2.1", "1.2.840.10008.1.2"};

OFList<OFString> uid_list(const std::vector<std::string>& uids) {
    OFList<OFString> list;
    for (const std::string& uid : uids) list.push_back(uid.c_str());
    return list;
}

// A port the kernel reports free right now. DCMTK 3.6.7 does not listen at all when asked for port 0,
// so the ephemeral port is chosen here and handed to it; start() retries when another process takes it
// in between.
std::uint16_t pick_free_port() {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) throw Error(ErrorCode::Io, "cannot create a socket to pick a free DICOM port");
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_ANY);
    socklen_t length = sizeof(address);
    const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) == 0 &&
                    ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) == 0;
    ::close(fd);
    if (!ok) throw Error(ErrorCode::Io, "cannot pick a free DICOM port");
    return ntohs(address.sin_port);
}

// DCMTK keeps the socket of a connection protected; a member pointer taken through a derived class is
// the standard way to read it without changing DCMTK.
struct ConnectionSocket : DcmTransportConnection {
    static DcmNativeSocketType of(DcmTransportConnection& connection) {
        return (connection.*(&ConnectionSocket::getSocket))();
    }
};

// A duplicate of the association's socket, owned by the server: shutting it down ends a stuck association
// from another thread, and as a separate descriptor it cannot be reused by the kernel under us.
int duplicate_socket(T_ASC_Association* assoc) {
    auto* key = reinterpret_cast<PRIVATE_ASSOCIATIONKEY*>(assoc->DULassociation);
    if (key == nullptr || key->connection == nullptr) return -1;
    return ::dup(ConnectionSocket::of(*key->connection));
}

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
// - DcmSCPPool constructs its workers itself (DcmSCPPool<SCP>::SCPWorker derives from SCP and is default
//   constructed), so each association's AssociationInfo, the services and the file counter could only
//   reach it through globals;
// - it rejects surplus associations itself, so the rejection (and the calling/called AE checks done here
//   before negotiation) could not be reported through the AssociationObserver and metrics;
// - stop() here ends a stuck association by shutting down a duplicate of its socket after stop_grace;
//   DcmSCPPool's stopAfterCurrentAssociations() only lets running associations finish, it has no way to
//   end one from another thread;
// - DCMTK 3.6.7 does not listen at all on port 0 (see pick_free_port()).
// Receiving C-STORE bit-preserving straight to a file with per-instance disk-full handling is done inside
// the DcmThreadSCP (store_scp.cpp) and would be the same under either.
struct DicomServer::Impl {
    struct Worker {
        std::thread thread;
        int socket = -1;  // duplicate, see duplicate_socket()
        bool done = false;
    };

    DicomServerConfig config;
    DicomServices services;
    DcmSharedSCPConfig scp_config;
    T_ASC_Network* network = nullptr;
    std::uint16_t port = 0;
    std::thread acceptor;
    std::atomic<bool> stopping{false};
    std::atomic<std::uint64_t> next_id{0};
    std::atomic<std::uint64_t> file_counter{0};

    mutable std::mutex mutex;
    std::condition_variable worker_done;
    std::list<Worker> workers;  // std::list: a Worker's address stays valid while it runs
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
        std::lock_guard lock(mutex);
        if (active >= config.max_associations) {
            result = ASC_RESULT_REJECTEDTRANSIENT;
            source = ASC_SOURCE_SERVICEPROVIDER_PRESENTATION_RELATED;
            reason = ASC_REASON_SP_PRES_LOCALLIMITEXCEEDED;
            return "too many associations (" + std::to_string(active) + " of " +
                   std::to_string(config.max_associations) + ")";
        }
        return {};
    }

    void accept_loop() {
        while (!stopping.load()) {
            reap_finished();
            // Waiting here rather than in ASC_receiveAssociation: on its own timeout DCMTK 3.6.7 leaves an
            // uninitialised association key that cannot be freed safely.
            if (!ASC_associationWaiting(network, kAcceptPollSeconds)) continue;
            T_ASC_Association* assoc = nullptr;
            const OFCondition cond = ASC_receiveAssociation(network, &assoc, kMaxReceivePdu);
            if (cond.bad()) {
                // A peer that connected but did not complete its association request.
                if (assoc) {
                    ASC_dropSCPAssociation(assoc);
                    ASC_destroyAssociation(&assoc);
                }
                continue;
            }
            AssociationInfo info;
            info.id = ++next_id;
            info.calling_ae = assoc->params->DULparams.callingAPTitle;
            info.called_ae = assoc->params->DULparams.calledAPTitle;
            info.peer_address = assoc->params->DULparams.callingPresentationAddress;

            T_ASC_RejectParametersResult result{};
            T_ASC_RejectParametersSource source{};
            T_ASC_RejectParametersReason reason{};
            const std::string refusal = refusal_reason(info, result, source, reason);
            if (!refusal.empty()) {
                reject(assoc, result, source, reason);
                if (services.observer) services.observer->on_association_rejected(info, refusal);
                continue;
            }
            start_worker(assoc, std::move(info));
        }
    }

    void start_worker(T_ASC_Association* assoc, AssociationInfo info) {
        std::lock_guard lock(mutex);
        ++active;
        Worker& worker = workers.emplace_back();
        worker.socket = duplicate_socket(assoc);
        worker.thread = std::thread([this, &worker, assoc, info = std::move(info)] {
            std::string failure;
            try {
                AssociationScp scp(config, services, info, file_counter);
                scp.setSharedConfig(scp_config);
                scp.serve(assoc);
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
            worker.done = true;
            --active;
            worker_done.notify_all();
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
        ASC_dropNetwork(&network);
        network = nullptr;
        {
            std::unique_lock lock(mutex);
            worker_done.wait_for(lock, config.stop_grace, [this] { return active == 0; });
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
    constexpr int kAttempts = 5;
    OFCondition cond = EC_Normal;
    for (int attempt = 0; attempt < (s.config.port == 0 ? kAttempts : 1); ++attempt) {
        const std::uint16_t port = s.config.port == 0 ? pick_free_port() : s.config.port;
        T_ASC_Network* network = nullptr;
        cond = ASC_initializeNetwork(NET_ACCEPTOR, int(port), int(s.config.acse_timeout.count()), &network);
        if (cond.good()) {
            s.network = network;
            s.port = port;
            break;
        }
    }
    if (cond.bad())
        throw Error(ErrorCode::Io, "cannot listen on DICOM port " + std::to_string(s.config.port) + ": " + cond.text());
    s.stopping = false;
    s.acceptor = std::thread([&s] { s.accept_loop(); });
}

void DicomServer::stop() { impl_->stop(); }

std::uint16_t DicomServer::bound_port() const { return impl_->port; }

int DicomServer::active_associations() const {
    std::lock_guard lock(impl_->mutex);
    return impl_->active;
}

}  // namespace scalestain
