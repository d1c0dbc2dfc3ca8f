// The DICOM SCP of the daemon: accepts associations from PACS and scanners, answers C-ECHO, receives
// C-STORE straight to files (bit-preserving: the data set is written exactly as received, in the transfer
// syntax it was sent in, never held whole in memory) and hands each file to StoreHandler::on_store,
// answers C-FIND through FindHandler::on_find, and serves C-MOVE and C-GET through
// RetrieveHandler::on_retrieve / resolve_move_destination / on_retrieve_finished, each only when
// DicomServices has that handler, in both query/retrieve information models, Study Root and Patient Root
// (Query::model tells the handler which). C-MOVE sends the files over a new association to the destination
// (store_scu.hpp), C-GET on the requesting association, in the storage contexts the peer proposed for
// itself as SCP (role selection), each accepted in the syntax the peer lists first among ours. Either way a
// file goes out as stored when the receiver accepted its syntax (an uncompressed one also in Explicit or
// Implicit VR Little Endian), else transcoded frame by frame to an uncompressed syntax it accepted, in a
// temporary file in temp_directory (dicom/read/instance_transcoder.hpp: every syntax the slide reader
// decodes, lossy history kept); a file that can go out in no accepted context is a failed sub-operation
// whose Error Comment names its SOP class and transfer syntax. Without a StoreHandler but with a
// RetrieveHandler, the storage contexts are still negotiated (C-GET needs them) and an incoming C-STORE is
// answered 0x0122 (SOP class not supported). Pending responses carry remaining/completed/failed/warning
// counts; the final status is success, 0xB000 (some failed), 0xA702 (all failed), 0xFE00 (C-GET
// cancelled), 0xA801 (unknown move destination) or the query_failure_status() of the handler's Error, with
// the Failed SOP Instance UID List when any failed (but to a DCMTK C-GET peer, whose DcmSCU never reads a
// C-GET response's data set: an unread one would make its association release fail).
//
// A C-STORE whose file cannot be written (disk full, quota: 0xA700; other errors: 0x0110) is refused after
// the rest of its data set has been read, so the association goes on with the next instance.
//
// The accept loop only accepts TCP connections; each connection's TLS handshake (on a TLS port) and
// A-ASSOCIATE-RQ are read and negotiated on its own thread within association_timeout (after which the connection is
// closed), so slow or silent peers never delay another one. A connection takes one of max_associations slots from its
// acceptance on, while its request is pending too; a connection beyond them is answered at once with A-ASSOCIATE-RJ
// (transient, "local limit exceeded") without reading its request, never queued. An unknown calling AE (when a list is
// set) or a called AE other than ours is rejected permanently; presentation contexts of other SOP classes are refused
// (abstract syntax not supported).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dicom/net/query_types.hpp"
#include "pipeline/base/tls_settings.hpp"

namespace scalestain {

inline constexpr const char* kVerificationSopClass = "1.2.840.10008.1.1";
inline constexpr const char* kStudyRootFindSopClass = "1.2.840.10008.5.1.4.1.2.2.1";
inline constexpr const char* kStudyRootMoveSopClass = "1.2.840.10008.5.1.4.1.2.2.2";
inline constexpr const char* kStudyRootGetSopClass = "1.2.840.10008.5.1.4.1.2.2.3";
inline constexpr const char* kPatientRootFindSopClass = "1.2.840.10008.5.1.4.1.2.1.1";
inline constexpr const char* kPatientRootMoveSopClass = "1.2.840.10008.5.1.4.1.2.1.2";
inline constexpr const char* kPatientRootGetSopClass = "1.2.840.10008.5.1.4.1.2.1.3";

// Every transfer syntax the slide reader decodes: Explicit VR LE, Implicit VR LE, Deflated Explicit VR LE,
// JPEG baseline and extended, JPEG 2000 lossless and lossy, JPEG-LS lossless and near-lossless, RLE.
// Listed in the order the server prefers when a peer proposes several in one presentation context to send
// instances in (for the contexts a C-GET peer receives in, the peer's order decides).
std::vector<std::string> default_storage_transfer_syntaxes();

struct DicomServerConfig {
    std::string ae_title = "SCALESTAIN";
    std::string bind_address = "0.0.0.0";  // IPv4 literal of the interface listened on; 0.0.0.0: all
    std::uint16_t port = 11112;            // 0: an ephemeral port, see DicomServer::bound_port()
    int max_associations = 8;
    std::vector<std::string> allowed_calling_aes;  // empty: any calling AE
    std::chrono::seconds association_timeout{30};  // from accepting a connection to its whole A-ASSOCIATE-RQ
    std::chrono::seconds acse_timeout{30};         // association release; association setup of C-MOVE
    // Waiting for the next message, PDU or any byte of one (a peer stalled mid-PDU included).
    std::chrono::seconds dimse_timeout{60};
    std::chrono::seconds stop_grace{10};  // stop(): how long running associations may finish
    std::string temp_directory;           // where incoming instances are received; must exist
    std::vector<std::string> storage_sop_classes = {"1.2.840.10008.5.1.4.1.1.77.1.6"};  // VL WSI
    std::vector<std::string> storage_transfer_syntaxes = default_storage_transfer_syntaxes();
    // With a certificate, the port speaks DICOM TLS only (PS3.15 B.9-B.11; dicom/net/detail/tls_layer.hpp):
    // start() loads the files and fails naming `tls_config_key`, the setting and the file when one is bad.
    TlsSettings tls;
    std::string tls_config_key = "dicom.tls";
};

struct AssociationInfo {
    std::uint64_t id = 0;               // unique within the server's lifetime, starting at 1
    std::string calling_ae, called_ae;  // empty until the A-ASSOCIATE-RQ has arrived
    std::string peer_address;
};

// A received instance, already checked to be a parsable DICOM data set whose SOP Class and Instance UIDs
// are those of the C-STORE command.
struct IncomingInstance {
    std::string temp_path;  // Part 10 file: meta header written by the server, data set as received
    std::string calling_ae, sop_class_uid, sop_instance_uid, transfer_syntax_uid, peer_address;
    std::uint64_t association_id = 0;
};

enum class StoreReply {
    Stored,         // taken over (the handler moved or copied the file)
    AlreadyStored,  // an identical instance was stored before: answered as success, the file is dropped
};

// The services the server offers, each an optional interface (a null pointer in DicomServices: that
// service's SOP classes are not negotiated). Every method may be called concurrently from different
// associations (one thread per association), so implementations must be thread-safe. Exceptions other
// than scalestain::Error are answered as processing failures.

// C-STORE of the configured storage SOP classes.
class StoreHandler {
public:
    virtual ~StoreHandler() = default;
    // Takes over the file at instance.temp_path (moves it away) or throws scalestain::Error; the code is
    // mapped to the C-STORE status by store_failure_status() (dimse_status.hpp). A file left at
    // temp_path is deleted by the server after the call.
    virtual StoreReply on_store(const IncomingInstance& instance) = 0;
    // A C-STORE answered with a failure status: the status and why, for logs and metrics.
    virtual void on_store_refused(const IncomingInstance&, std::uint16_t /*status*/, const std::string& /*why*/) {}
    // A C-STORE whose data set never arrived whole because the DIMSE stream broke (the peer vanished, or
    // broke the protocol, as with an odd-length fragment): no status can be sent, the association ends.
    virtual void on_store_aborted(const IncomingInstance&, const std::string& /*why*/) {}
};

// C-FIND, Study Root and Patient Root (Query::model).
class FindHandler {
public:
    virtual ~FindHandler() = default;
    // Yields each match through `sink`; throws scalestain::Error to fail the query (mapped by
    // query_failure_status()).
    virtual void on_find(const Query& query, const MatchSink& sink) = 0;
};

// How the C-STORE sub-operations of one C-MOVE or C-GET went, for the logs and the audit.
struct RetrieveOutcome {
    std::string move_destination;  // the C-MOVE destination AE title; empty for a C-GET
    std::size_t instances = 0;     // the files on_retrieve named
    std::size_t completed = 0, warning = 0, failed = 0;
    bool cancelled = false;  // the peer cancelled the C-GET: the rest was not sent
    struct Failure {
        std::string sop_instance_uid, path;
        std::string reason;  // why it was not sent or what the receiver answered
    };
    std::vector<Failure> failures;  // one per failed sub-operation
    std::string broken;             // why the retrieve ended early (destination unreachable, association broke)
};

// C-MOVE and C-GET, Study Root and Patient Root (Query::model).
class RetrieveHandler {
public:
    virtual ~RetrieveHandler() = default;
    // The files of the instances matching `query`; throws scalestain::Error to refuse the retrieve
    // (mapped by query_failure_status()).
    virtual std::vector<std::string> on_retrieve(const Query& query) = 0;
    // Where C-MOVE destination `ae_title` listens; nullopt answers 0xA801 "Move destination unknown".
    virtual std::optional<MoveDestination> resolve_move_destination(const std::string& ae_title) = 0;
    // Once per retrieve whose files on_retrieve returned, after its last sub-operation (also when it ended
    // early); on the association's thread. Exceptions are ignored.
    virtual void on_retrieve_finished(const Query& /*query*/, const RetrieveOutcome& /*outcome*/) {}
};

// How the wait for a connection's A-ASSOCIATE-RQ ended.
enum class HandshakeEnd {
    Received,   // it arrived whole (the association is then rejected or served)
    TimedOut,   // association_timeout passed first
    TlsFailed,  // the TLS handshake failed: a plain peer on the TLS port, a certificate not trusted or missing
    Failed,     // the peer closed the connection or sent something else than a request
};

// Association events, for logs and metrics.
class AssociationObserver {
public:
    virtual ~AssociationObserver() = default;
    // A TCP connection was accepted into a slot; its A-ASSOCIATE-RQ is awaited (info has the peer only).
    virtual void on_handshake_started(const AssociationInfo&) {}
    // The wait for the A-ASSOCIATE-RQ (after the TLS handshake on a TLS port) is over: `failure` is empty
    // when it arrived (the association is then rejected or started), else why not.
    virtual void on_handshake_ended(const AssociationInfo&, HandshakeEnd /*end*/, const std::string& /*failure*/) {}
    virtual void on_association_started(const AssociationInfo&) {}
    // `how`: "released", "aborted" (by the peer), or the error that ended the association.
    virtual void on_association_ended(const AssociationInfo&, const std::string& /*how*/) {}
    // A rejected association request (too many associations, calling or called AE not accepted). Over the
    // limit the request is not read: info has the peer address only.
    virtual void on_association_rejected(const AssociationInfo&, const std::string& /*reason*/) {}
    // The service of an association failed outside any DIMSE operation (an exception a handler or DCMTK
    // threw where no response could carry it): the association is gone.
    virtual void on_association_failed(const AssociationInfo&, const std::string& /*what*/) {}
};

// What the server offers. Not owned: each one must outlive the server.
struct DicomServices {
    StoreHandler* store = nullptr;
    FindHandler* find = nullptr;
    RetrieveHandler* retrieve = nullptr;
    AssociationObserver* observer = nullptr;
};

class DicomServer {
public:
    // Keeps the pointers of `services`, which must outlive the server. Throws Error(InvalidArgument) for
    // an empty or over-long AE title, max_associations < 1, a bind_address that is no IPv4 literal, or a
    // temp_directory that is not a folder.
    DicomServer(DicomServerConfig config, DicomServices services);
    // Stops the server (see stop()).
    ~DicomServer();
    DicomServer(const DicomServer&) = delete;
    DicomServer& operator=(const DicomServer&) = delete;

    // Opens the listening port and starts accepting associations on a background thread. Throws
    // Error(Io) when the port cannot be opened, Error(InvalidArgument) when already started or a TLS file
    // is missing, unreadable or does not fit (make_tls_layer).
    void start();
    // Stops accepting, lets running associations finish for up to stop_grace, then aborts the rest and
    // waits for their threads. Idempotent; safe to call from any thread but not from a handler.
    void stop();
    // The port listened on (the ephemeral one when configured with 0); 0 before start().
    std::uint16_t bound_port() const;
    // Associations being served right now (their A-ASSOCIATE-RQ received). Thread-safe.
    int active_associations() const;
    // Connections whose A-ASSOCIATE-RQ is still awaited. Thread-safe.
    int pending_handshakes() const;
    // The configured limit of active associations and pending handshakes together.
    int max_associations() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace scalestain
