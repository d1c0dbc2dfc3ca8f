// Publishing a conversion's result: every derived file is stored in the InstanceStore (origin derived, from
// the source series) and queued in the outbox for every destination; then the derived series of the same
// source that this result did not write again (those of earlier runs: a rerun after more instances arrived)
// are withdrawn: they leave the outbox and the store, and every destination that received them gets an IOCM
// rejection note for them (dicom/write/rejection_note.hpp), stored and sent like a derived instance.
//
// Crash safety: every step is durable before the next one starts, in this order, so that a crash between
// any two leaves a state that publishing the same result again (the job's rerun) completes:
//   1. each derived instance is stored (file and index row on disk) before its outbox entries are queued;
//      a rerun finds it stored (Duplicate) and queues it again (Outbox::enqueue is idempotent);
//   2. every instance of this result is stored and queued before any stale series is touched: the
//      destinations never lose the old series before the new one is on its way;
//   3. the rejection note is stored and queued before the outbox forgets who received the stale instances
//      (its recipients are read from their entries); its UID follows from the rejected instances, so a rerun
//      finds the note of a crashed run stored and sends that one;
//   4. the stale instances' outbox entries are deleted before the instances leave the store
//      (InstanceStore::remove wants them gone first).
// The caller marks the work done (JobQueue::complete) only after publish() returned, so a job is never done
// before its result is durable and queued.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "service/convert/slide_converter.hpp"
#include "service/store/instance_store.hpp"

namespace scalestain {

class InstanceCatalog;
class Outbox;

struct PublisherOptions {
    std::vector<std::string> destinations;  // names the outbox sends each derived instance to
    // Called after instances were queued in (or withdrawn from) the outbox for a destination, so a sender
    // can start at once. Must be thread-safe; what it throws, publish() throws.
    std::function<void()> on_outbox_enqueued;
};

// One result to publish.
struct PublicationRequest {
    std::int64_t job_id = 0;         // for the log lines
    std::string source_series_uid;   // the series the result was derived from
    std::string study_instance_uid;  // its study: where stale derived series are looked for
    std::string staging_directory;   // an existing folder the rejection note is written to before it is stored
};

struct Publication {
    // This result's derived series, in its order: each pyramid, followed by its Parametric Map when it has one.
    std::vector<std::string> derived_series;
    std::size_t stored = 0;     // instances stored or found stored (not those kept apart as conflicts)
    std::size_t withdrawn = 0;  // instances of stale series that left the store
};

class DerivedPublisher {
public:
    // Keeps references; all must outlive this. `read_meta` reads the index attributes of a written file.
    DerivedPublisher(InstanceStore& store, InstanceCatalog& catalog, Outbox& outbox, HeaderReader read_meta,
                     PublisherOptions options);

    // Publishes `result` (see above). The written files are moved into the store (those kept apart as
    // conflicts are logged, event=derived_conflict, and neither counted nor queued). Throws what the store,
    // the catalog and the outbox throw (Error(Io), Error(ResourceExhausted) when storage is full), what
    // read_meta and write_rejection_note throw and what on_outbox_enqueued throws; what was done before
    // the throw stays done (see the ordering above): the instances stored so far stay stored and queued,
    // the later ones stay in their folder, and no stale series is withdrawn unless all were stored.
    // Thread-safe for different sources; two publications of one source must not overlap (the job queue
    // runs one job of a series at a time).
    Publication publish(const PublicationRequest& request, const ConversionResult& result);

private:
    // Step 1 for one written file; false when it was kept apart as a conflict.
    bool store_and_queue(const PublicationRequest& request, const WrittenInstance& written);
    // Steps 3 and 4: withdraws the derived series of the source other than `current`; returns how many
    // instances left the store.
    std::size_t replace_stale_series(const PublicationRequest& request, const std::vector<std::string>& current);

    InstanceStore& store_;
    InstanceCatalog& catalog_;
    Outbox& outbox_;
    HeaderReader read_meta_;
    PublisherOptions options_;
};

}  // namespace scalestain
