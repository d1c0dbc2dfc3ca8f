// Read-only queries over the store's index, for the converter (instances of a series), the query/retrieve
// handlers (study, series and instance rows with their attributes; attribute matching is the caller's)
// and the job API. Uses its own connection, so queries run beside stores.
#pragma once

#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "service/store/instance_records.hpp"
#include "service/common/index_db.hpp"

namespace scalestain {

class InstanceCatalog {
public:
    // Opens the index of the store at `index` (creating and migrating it if needed). Throws what
    // connect_index() throws.
    explicit InstanceCatalog(const IndexLocation& index);

    // Every method is thread-safe (calls serialise on an internal mutex) and throws Error(Io) when the
    // index cannot be read.

    // All studies, ordered by Study Instance UID, with their series and instance counts.
    std::vector<StudyRecord> studies();
    std::optional<StudyRecord> find_study(const std::string& study_instance_uid);

    // Series of one study (empty when the study is unknown), ordered by Series Number then UID.
    std::vector<SeriesRecord> series_of_study(const std::string& study_instance_uid);
    std::optional<SeriesRecord> find_series(const std::string& series_instance_uid);
    // Every series of every study, ordered as series_of_study() within each study, studies by UID.
    std::vector<SeriesRecord> all_series();

    // Instances of one series (empty when unknown), ordered by Instance Number then UID; paths are absolute.
    std::vector<StoredInstance> instances_of_series(const std::string& series_instance_uid);
    std::optional<StoredInstance> find_instance(const std::string& sop_instance_uid);
    // Every instance of the store (not the conflicts), ordered by series UID, then as instances_of_series().
    std::vector<StoredInstance> all_instances();

    // Number of objects kept apart as conflicts.
    std::int64_t conflict_count();

private:
    std::vector<StudyRecord> query_studies(const char* where, const std::string* key);
    // `key` binds the one parameter of `where`; nullptr when `where` has none.
    std::vector<SeriesRecord> query_series(const char* where, const std::string* key, const char* order = "");
    std::vector<StoredInstance> query_instances(const char* where, const std::string* key, const char* order = "");

    std::string root_;
    std::mutex mutex_;
    Database db_;
};

}  // namespace scalestain
