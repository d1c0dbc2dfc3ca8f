// Plain records of what the store holds: the identifying attributes of a received DICOM instance and the
// rows the index answers queries with. No behaviour; shared by the store, its catalog and their callers.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace scalestain {

// Identifying attributes of one DICOM instance, as read from its header (plus the calling AE title of the
// association that sent it). Empty strings stand for absent attributes.
struct InstanceMeta {
    std::string sop_class_uid;
    std::string sop_instance_uid;
    std::string series_instance_uid;
    std::string study_instance_uid;
    std::string patient_id;
    std::string patient_name;
    std::string study_date;
    std::string study_time;
    std::string study_description;
    std::string accession_number;
    std::string modality;
    std::string series_description;
    std::optional<std::int64_t> series_number;
    std::optional<std::int64_t> instance_number;
    std::string transfer_syntax_uid;
    std::string calling_ae;
};

enum class Origin { Received, Derived };

// "received" / "derived", as stored in the index.
const char* to_string(Origin origin) noexcept;

// Where an instance came from: sent to us, or computed by a conversion of `derived_from_series`.
struct Provenance {
    Origin origin = Origin::Received;
    std::string derived_from_series;
};

// One indexed instance.
struct StoredInstance {
    InstanceMeta meta;
    Provenance provenance;
    std::string path;  // absolute
    std::uint64_t size_bytes = 0;
    std::string sha256;
    std::int64_t received_at_ms = 0;  // Unix epoch, milliseconds
};

struct StudyRecord {
    std::string study_instance_uid;
    std::string patient_id;
    std::string patient_name;
    std::string study_date;
    std::string study_time;
    std::string study_description;
    std::string accession_number;
    std::int64_t series_count = 0;
    std::int64_t instance_count = 0;
};

struct SeriesRecord {
    std::string series_instance_uid;
    std::string study_instance_uid;
    std::string modality;
    std::string series_description;
    std::optional<std::int64_t> series_number;
    Provenance provenance;
    std::int64_t instance_count = 0;
};

}  // namespace scalestain
