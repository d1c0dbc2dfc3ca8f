#include "service/store/instance_catalog.hpp"

#include <filesystem>

#include "service/common/index_db.hpp"

namespace scalestain {
namespace {

Origin origin_from(const std::string& text) { return text == "derived" ? Origin::Derived : Origin::Received; }

template <typename T>
std::optional<T> first(std::vector<T> rows) {
    if (rows.empty()) return std::nullopt;
    return std::move(rows.front());
}

}  // namespace

InstanceCatalog::InstanceCatalog(const IndexLocation& index) : root_(index.storage_root), db_(connect_index(index)) {}

std::vector<StudyRecord> InstanceCatalog::query_studies(const char* where, const std::string* key) {
    std::lock_guard lock(mutex_);
    Statement rows = db_.prepare(
        std::string("SELECT st.study_instance_uid, st.patient_id, st.patient_name, st.study_date, st.study_time,"
                    " st.study_description, st.accession_number,"
                    " (SELECT count(*) FROM series se WHERE se.study_instance_uid = st.study_instance_uid),"
                    " (SELECT count(*) FROM instances i JOIN series se USING (series_instance_uid)"
                    "  WHERE se.study_instance_uid = st.study_instance_uid)"
                    " FROM studies st ") +
        where + " ORDER BY st.study_instance_uid");
    if (key) rows.bind(1, *key);
    std::vector<StudyRecord> out;
    while (rows.step()) {
        out.push_back({rows.column_text(0), rows.column_text(1), rows.column_text(2), rows.column_text(3),
                       rows.column_text(4), rows.column_text(5), rows.column_text(6), rows.column_int64(7),
                       rows.column_int64(8)});
    }
    return out;
}

std::vector<SeriesRecord> InstanceCatalog::query_series(const char* where, const std::string* key, const char* order) {
    std::lock_guard lock(mutex_);
    Statement rows = db_.prepare(
        std::string("SELECT se.series_instance_uid, se.study_instance_uid, se.modality, se.series_description,"
                    " se.series_number, se.origin, se.derived_from_series,"
                    " (SELECT count(*) FROM instances i WHERE i.series_instance_uid = se.series_instance_uid)"
                    " FROM series se ") +
        where + " ORDER BY " + order + "se.series_number IS NULL, se.series_number, se.series_instance_uid");
    if (key) rows.bind(1, *key);
    std::vector<SeriesRecord> out;
    while (rows.step()) {
        SeriesRecord r;
        r.series_instance_uid = rows.column_text(0);
        r.study_instance_uid = rows.column_text(1);
        r.modality = rows.column_text(2);
        r.series_description = rows.column_text(3);
        r.series_number = rows.column_optional_int64(4);
        r.provenance = {origin_from(rows.column_text(5)), rows.column_text(6)};
        r.instance_count = rows.column_int64(7);
        out.push_back(std::move(r));
    }
    return out;
}

std::vector<StoredInstance> InstanceCatalog::query_instances(const char* where, const std::string* key,
                                                             const char* order) {
    std::lock_guard lock(mutex_);
    Statement rows = db_.prepare(
        std::string("SELECT i.sop_class_uid, i.sop_instance_uid, i.series_instance_uid, se.study_instance_uid,"
                    " st.patient_id, st.patient_name, st.study_date, st.study_time, st.study_description,"
                    " st.accession_number, se.modality, se.series_description, se.series_number,"
                    " i.instance_number, i.transfer_syntax_uid, i.calling_ae, i.origin, i.derived_from_series,"
                    " i.path, i.size_bytes, i.sha256, i.received_at"
                    " FROM instances i JOIN series se USING (series_instance_uid)"
                    " JOIN studies st ON st.study_instance_uid = se.study_instance_uid ") +
        where + " ORDER BY " + order + "i.instance_number IS NULL, i.instance_number, i.sop_instance_uid");
    if (key) rows.bind(1, *key);
    std::vector<StoredInstance> out;
    while (rows.step()) {
        StoredInstance r;
        InstanceMeta& m = r.meta;
        m.sop_class_uid = rows.column_text(0);
        m.sop_instance_uid = rows.column_text(1);
        m.series_instance_uid = rows.column_text(2);
        m.study_instance_uid = rows.column_text(3);
        m.patient_id = rows.column_text(4);
        m.patient_name = rows.column_text(5);
        m.study_date = rows.column_text(6);
        m.study_time = rows.column_text(7);
        m.study_description = rows.column_text(8);
        m.accession_number = rows.column_text(9);
        m.modality = rows.column_text(10);
        m.series_description = rows.column_text(11);
        m.series_number = rows.column_optional_int64(12);
        m.instance_number = rows.column_optional_int64(13);
        m.transfer_syntax_uid = rows.column_text(14);
        m.calling_ae = rows.column_text(15);
        r.provenance = {origin_from(rows.column_text(16)), rows.column_text(17)};
        r.path = (std::filesystem::path(root_) / rows.column_text(18)).string();
        r.size_bytes = std::uint64_t(rows.column_int64(19));
        r.sha256 = rows.column_text(20);
        r.received_at_ms = rows.column_int64(21);
        out.push_back(std::move(r));
    }
    return out;
}

std::vector<StudyRecord> InstanceCatalog::studies() { return query_studies("", nullptr); }

std::optional<StudyRecord> InstanceCatalog::find_study(const std::string& study_instance_uid) {
    return first(query_studies("WHERE st.study_instance_uid = ?", &study_instance_uid));
}

std::vector<SeriesRecord> InstanceCatalog::series_of_study(const std::string& study_instance_uid) {
    return query_series("WHERE se.study_instance_uid = ?", &study_instance_uid);
}

std::optional<SeriesRecord> InstanceCatalog::find_series(const std::string& series_instance_uid) {
    return first(query_series("WHERE se.series_instance_uid = ?", &series_instance_uid));
}

std::vector<SeriesRecord> InstanceCatalog::all_series() { return query_series("", nullptr, "se.study_instance_uid, "); }

std::vector<StoredInstance> InstanceCatalog::instances_of_series(const std::string& series_instance_uid) {
    return query_instances("WHERE i.series_instance_uid = ?", &series_instance_uid);
}

std::optional<StoredInstance> InstanceCatalog::find_instance(const std::string& sop_instance_uid) {
    return first(query_instances("WHERE i.sop_instance_uid = ?", &sop_instance_uid));
}

std::vector<StoredInstance> InstanceCatalog::all_instances() {
    return query_instances("", nullptr, "i.series_instance_uid, ");
}

std::int64_t InstanceCatalog::conflict_count() {
    std::lock_guard lock(mutex_);
    Statement count = db_.prepare("SELECT count(*) FROM conflicts");
    count.step();
    return count.column_int64(0);
}

}  // namespace scalestain
