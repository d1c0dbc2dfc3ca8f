#include "service/publish/derived_publisher.hpp"

#include <algorithm>

#include "dicom/write/rejection_note.hpp"
#include "service/common/log.hpp"
#include "service/forward/outbox.hpp"
#include "service/store/instance_catalog.hpp"

namespace scalestain {
namespace {

// Series Number of the rejection notes: below the pyramids' 9000..9199 and their previews' 9500..9699.
constexpr int kRejectionNoteSeriesNumber = 8999;

std::string joined(const std::vector<std::string>& items) {
    std::string out;
    for (const std::string& s : items) out += (out.empty() ? "" : ",") + s;
    return out;
}

}  // namespace

DerivedPublisher::DerivedPublisher(InstanceStore& store, InstanceCatalog& catalog, Outbox& outbox,
                                   HeaderReader read_meta, PublisherOptions options)
    : store_(store),
      catalog_(catalog),
      outbox_(outbox),
      read_meta_(std::move(read_meta)),
      options_(std::move(options)) {}

Publication DerivedPublisher::publish(const PublicationRequest& request, const ConversionResult& result) {
    Publication out;
    for (const ConvertedPyramid& pyramid : result.pyramids) {
        out.derived_series.push_back(pyramid.series_instance_uid);
        // A pyramid's Parametric Map is stored and sent like its WSI series (and replaced with it).
        std::vector<WrittenInstance> written_instances = pyramid.instances;
        if (pyramid.parametric_map) {
            out.derived_series.push_back(pyramid.parametric_map->series_instance_uid);
            written_instances.insert(written_instances.end(), pyramid.parametric_map->instances.begin(),
                                     pyramid.parametric_map->instances.end());
        }
        for (const WrittenInstance& written : written_instances) out.stored += store_and_queue(request, written);
    }
    out.withdrawn = replace_stale_series(request, out.derived_series);
    if (!options_.destinations.empty() && (out.stored || out.withdrawn) && options_.on_outbox_enqueued)
        options_.on_outbox_enqueued();
    return out;
}

bool DerivedPublisher::store_and_queue(const PublicationRequest& request, const WrittenInstance& written) {
    const InstanceMeta meta = read_meta_(written.path);
    const StoreResult stored = store_.store(written.path, meta, Provenance{Origin::Derived, request.source_series_uid});
    if (stored.outcome == StoreOutcome::Conflict) {
        log_warn("derived_conflict", {{"job", request.job_id},
                                      {"sop", meta.sop_instance_uid},
                                      {"kept_as", stored.path},
                                      {"reason", "a different derived object is stored under this UID"}});
        return false;
    }
    for (const std::string& destination : options_.destinations)
        outbox_.enqueue(meta.sop_instance_uid, destination, WallClock::now());
    return true;
}

std::size_t DerivedPublisher::replace_stale_series(const PublicationRequest& request,
                                                   const std::vector<std::string>& current) {
    std::vector<std::string> stale_series;
    std::vector<StoredInstance> stale;
    for (const SeriesRecord& s : catalog_.series_of_study(request.study_instance_uid)) {
        if (s.provenance.origin != Origin::Derived || s.provenance.derived_from_series != request.source_series_uid)
            continue;
        // Rejection notes stay: they are what tells the destinations.
        if (s.modality == "KO") continue;
        if (std::find(current.begin(), current.end(), s.series_instance_uid) != current.end()) continue;
        stale_series.push_back(s.series_instance_uid);
        for (StoredInstance& inst : catalog_.instances_of_series(s.series_instance_uid))
            stale.push_back(std::move(inst));
    }
    if (stale.empty()) return 0;
    std::vector<std::string> uids;
    for (const StoredInstance& inst : stale) uids.push_back(inst.meta.sop_instance_uid);

    const std::vector<std::string> recipients = outbox_.recipients(uids);
    std::string note_uid;
    if (!recipients.empty()) {
        RejectionNoteSpec spec;
        spec.representative_path = stale.front().path;
        for (const StoredInstance& inst : stale)
            spec.rejected.push_back({inst.meta.sop_class_uid, inst.meta.sop_instance_uid, inst.meta.series_instance_uid,
                                     inst.meta.study_instance_uid});
        spec.derived_from_series = request.source_series_uid;
        spec.series_number = kRejectionNoteSeriesNumber;
        spec.output_directory = request.staging_directory;
        note_uid = rejection_note_uids(spec).sop_instance_uid;
        // Stored by an earlier run of this job that crashed afterwards: send that one.
        if (!catalog_.find_instance(note_uid)) {
            const WrittenInstance note = write_rejection_note(spec);
            store_.store(note.path, read_meta_(note.path), Provenance{Origin::Derived, request.source_series_uid});
        }
        for (const std::string& destination : recipients) outbox_.enqueue(note_uid, destination, WallClock::now());
    }
    outbox_.withdraw(uids);
    const std::size_t removed = store_.remove(uids);
    log_info("derived_series_replaced", {{"job", request.job_id},
                                         {"series", request.source_series_uid},
                                         {"withdrawn_series", joined(stale_series)},
                                         {"instances", removed},
                                         {"rejection_note", note_uid},
                                         {"sent_to", joined(recipients)}});
    return removed;
}

}  // namespace scalestain
