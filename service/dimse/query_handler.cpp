#include "service/dimse/query_handler.hpp"

#include <algorithm>
#include <cctype>
#include <set>
#include <tuple>
#include <unordered_map>
#include <utility>

#include "pipeline/base/error.hpp"
#include "service/common/audit.hpp"
#include "service/common/glob_match.hpp"
#include "service/common/log.hpp"

namespace scalestain {
namespace {

constexpr std::uint32_t tag_of(std::uint16_t group, std::uint16_t element) {
    return (std::uint32_t(group) << 16) | element;
}

// Attributes of the catalog, by tag.
constexpr std::uint32_t kSpecificCharacterSet = tag_of(0x0008, 0x0005);
constexpr std::uint32_t kSopClassUid = tag_of(0x0008, 0x0016);
constexpr std::uint32_t kSopInstanceUid = tag_of(0x0008, 0x0018);
constexpr std::uint32_t kStudyDate = tag_of(0x0008, 0x0020);
constexpr std::uint32_t kStudyTime = tag_of(0x0008, 0x0030);
constexpr std::uint32_t kAccessionNumber = tag_of(0x0008, 0x0050);
constexpr std::uint32_t kRetrieveAeTitle = tag_of(0x0008, 0x0054);
constexpr std::uint32_t kModality = tag_of(0x0008, 0x0060);
constexpr std::uint32_t kModalitiesInStudy = tag_of(0x0008, 0x0061);
constexpr std::uint32_t kStudyDescription = tag_of(0x0008, 0x1030);
constexpr std::uint32_t kSeriesDescription = tag_of(0x0008, 0x103E);
constexpr std::uint32_t kPatientName = tag_of(0x0010, 0x0010);
constexpr std::uint32_t kPatientId = tag_of(0x0010, 0x0020);
constexpr std::uint32_t kStudyInstanceUid = tag_of(0x0020, 0x000D);
constexpr std::uint32_t kSeriesInstanceUid = tag_of(0x0020, 0x000E);
constexpr std::uint32_t kSeriesNumber = tag_of(0x0020, 0x0011);
constexpr std::uint32_t kInstanceNumber = tag_of(0x0020, 0x0013);
constexpr std::uint32_t kPatientRelatedStudies = tag_of(0x0020, 0x1200);
constexpr std::uint32_t kPatientRelatedSeries = tag_of(0x0020, 0x1202);
constexpr std::uint32_t kPatientRelatedInstances = tag_of(0x0020, 0x1204);
constexpr std::uint32_t kStudyRelatedSeries = tag_of(0x0020, 0x1206);
constexpr std::uint32_t kStudyRelatedInstances = tag_of(0x0020, 0x1208);
constexpr std::uint32_t kSeriesRelatedInstances = tag_of(0x0020, 0x1209);

// The values of one study, series or instance, by tag.
using Entity = std::unordered_map<std::uint32_t, std::string>;

std::string number_text(const std::optional<std::int64_t>& n) { return n ? std::to_string(*n) : std::string(); }

void add_study(Entity& e, const StudyRecord& s) {
    e[kStudyInstanceUid] = s.study_instance_uid;
    e[kPatientId] = s.patient_id;
    e[kPatientName] = s.patient_name;
    e[kStudyDate] = s.study_date;
    e[kStudyTime] = s.study_time;
    e[kStudyDescription] = s.study_description;
    e[kAccessionNumber] = s.accession_number;
}

void add_meta(Entity& e, const InstanceMeta& m) {
    e[kStudyInstanceUid] = m.study_instance_uid;
    e[kPatientId] = m.patient_id;
    e[kPatientName] = m.patient_name;
    e[kStudyDate] = m.study_date;
    e[kStudyTime] = m.study_time;
    e[kStudyDescription] = m.study_description;
    e[kAccessionNumber] = m.accession_number;
    e[kSeriesInstanceUid] = m.series_instance_uid;
    e[kModality] = m.modality;
    e[kSeriesDescription] = m.series_description;
    e[kSeriesNumber] = number_text(m.series_number);
    e[kSopInstanceUid] = m.sop_instance_uid;
    e[kSopClassUid] = m.sop_class_uid;
    e[kInstanceNumber] = number_text(m.instance_number);
}

void add_series(Entity& e, const SeriesRecord& s) {
    e[kSeriesInstanceUid] = s.series_instance_uid;
    e[kModality] = s.modality;
    e[kSeriesDescription] = s.series_description;
    e[kSeriesNumber] = number_text(s.series_number);
}

std::string trim(const std::string& text) {
    const auto first = text.find_first_not_of(' ');
    if (first == std::string::npos) return {};
    return text.substr(first, text.find_last_not_of(' ') - first + 1);
}

std::vector<std::string> split_values(const std::string& text) {
    std::vector<std::string> values;
    std::size_t start = 0;
    for (;;) {
        const std::size_t end = text.find('\\', start);
        values.push_back(trim(text.substr(start, end == std::string::npos ? std::string::npos : end - start)));
        if (end == std::string::npos) return values;
        start = end + 1;
    }
}

char fold(char c, bool ignore_case) { return ignore_case ? char(std::tolower(static_cast<unsigned char>(c))) : c; }

// '*' matches any run of characters (also none), '?' exactly one.
bool is_temporal(const std::string& vr) { return vr == "DA" || vr == "TM" || vr == "DT"; }

// VRs on which PS3.4 C.2.2.2.4 allows no wildcards.
bool takes_wildcards(const std::string& vr) {
    static const std::set<std::string> kExact = {"UI", "DA", "TM", "DT", "IS", "DS", "AS", "SL", "SS",
                                                 "US", "UL", "FL", "FD", "AT", "OB", "OW", "UN"};
    return kExact.count(vr) == 0;
}

// A range bound compares with the precision it is written in: "-1015" includes 10:15:30.
bool in_range(const std::string& range, const std::string& value) {
    const std::size_t dash = range.find('-');
    const std::string lower = range.substr(0, dash), upper = range.substr(dash + 1);
    if (value.empty()) return false;
    if (!lower.empty() && value < lower) return false;
    if (!upper.empty() && value.substr(0, upper.size()) > upper) return false;
    return true;
}

bool one_value_matches(const std::string& vr, const std::string& key, const std::string& value) {
    if (vr == "UI") {
        const std::vector<std::string> uids = split_values(key);
        return std::find(uids.begin(), uids.end(), value) != uids.end();
    }
    if (is_temporal(vr) && key.find('-') != std::string::npos) return in_range(key, value);
    const bool ignore_case = vr == "PN";
    if (takes_wildcards(vr) && key.find_first_of("*?") != std::string::npos) return glob_match(key, value, ignore_case);
    return key.size() == value.size() && std::equal(key.begin(), key.end(), value.begin(), [&](char a, char b) {
               return fold(a, ignore_case) == fold(b, ignore_case);
           });
}

void require_level_of_model(const Query& query) {
    if (query.level == QueryLevel::Patient && query.model == QueryModel::StudyRoot)
        throw Error(ErrorCode::InvalidArgument, "Query/Retrieve Level PATIENT is not part of the Study Root model");
}

const QueryAttribute* key_of(const Query& query, std::uint32_t tag) {
    for (const QueryAttribute& key : query.keys)
        if (tag_of(key.group, key.element) == tag) return &key;
    return nullptr;
}

bool asks_for(const Query& query, std::uint32_t tag) { return key_of(query, tag) != nullptr; }

// The UIDs a UID key restricts to, or nullopt when it is absent or universal.
std::optional<std::vector<std::string>> uid_list(const Query& query, std::uint32_t tag) {
    const QueryAttribute* key = key_of(query, tag);
    if (!key) return std::nullopt;
    const std::string value = trim(key->value);
    if (value.empty() || value == "*") return std::nullopt;
    return split_values(value);
}

// Bulk data and sequences: never in a match (DICOM JSON would have to inline them, a C-FIND response
// cannot hold them as strings).
bool is_binary(const std::string& vr) {
    static const std::set<std::string> kBinary = {"OB", "OD", "OF", "OL", "OV", "OW", "UN", "SQ"};
    return kBinary.count(vr) > 0;
}

// What the catalog holds of an entity at `level`, its values empty: the attributes find() matches on.
Entity known_attributes(QueryLevel level) {
    Entity e;
    if (level == QueryLevel::Patient) {
        e[kPatientId] = e[kPatientName] = "";
        e[kPatientRelatedStudies] = e[kPatientRelatedSeries] = e[kPatientRelatedInstances] = "";
        return e;
    }
    if (level == QueryLevel::Image) {
        add_meta(e, InstanceMeta{});
        return e;
    }
    add_study(e, StudyRecord{});
    if (level == QueryLevel::Study) {
        e[kStudyRelatedSeries] = e[kStudyRelatedInstances] = e[kModalitiesInStudy] = "";
    } else {
        add_series(e, SeriesRecord{});
        e[kSeriesRelatedInstances] = "";
    }
    return e;
}

bool entity_matches(const Query& query, const Entity& entity) {
    for (const QueryAttribute& key : query.keys) {
        const auto it = entity.find(tag_of(key.group, key.element));
        if (it == entity.end()) continue;  // not known to the catalog: a return key
        if (!attribute_matches(key.vr, key.value, it->second)) return false;
    }
    return true;
}

template <typename Record, typename Lookup>
void append_found(std::vector<Record>& out, const std::vector<std::string>& uids, Lookup lookup) {
    for (const std::string& uid : uids)
        if (auto found = lookup(uid)) out.push_back(std::move(*found));
}

// The patients of `studies` (by Patient ID, in its order; the name of the first study of each, by Study
// Instance UID), with their counts. A patient is no record of its own: it is what its studies share.
std::vector<Entity> patients_of(std::vector<StudyRecord> studies) {
    std::sort(studies.begin(), studies.end(), [](const StudyRecord& a, const StudyRecord& b) {
        return std::tie(a.patient_id, a.study_instance_uid) < std::tie(b.patient_id, b.study_instance_uid);
    });
    std::vector<Entity> out;
    std::int64_t count_studies = 0, count_series = 0, count_instances = 0;
    auto close = [&] {
        if (out.empty()) return;
        out.back()[kPatientRelatedStudies] = std::to_string(count_studies);
        out.back()[kPatientRelatedSeries] = std::to_string(count_series);
        out.back()[kPatientRelatedInstances] = std::to_string(count_instances);
    };
    for (const StudyRecord& study : studies) {
        if (out.empty() || out.back()[kPatientId] != study.patient_id) {
            close();
            Entity& e = out.emplace_back();
            e[kPatientId] = study.patient_id;
            e[kPatientName] = study.patient_name;
            count_studies = count_series = count_instances = 0;
        }
        ++count_studies;
        count_series += study.series_count;
        count_instances += study.instance_count;
    }
    close();
    return out;
}

}  // namespace

std::vector<QueryAttribute> unmatched_keys(const Query& query) {
    const Entity known = known_attributes(query.level);
    std::vector<QueryAttribute> out;
    for (const QueryAttribute& key : query.keys) {
        const std::string value = trim(key.value);
        if (value.empty() || value == "*") continue;
        if (is_binary(key.vr) || !known.count(tag_of(key.group, key.element))) out.push_back(key);
    }
    return out;
}

bool attribute_matches(const std::string& vr, const std::string& key, const std::string& value) {
    const std::string wanted = trim(key);
    if (wanted.empty() || wanted == "*") return true;
    for (const std::string& one : split_values(value))
        if (one_value_matches(vr, wanted, one)) return true;
    return false;
}

QueryHandler::QueryHandler(InstanceCatalog& catalog, std::map<std::string, Destination> destinations,
                           std::string retrieve_ae_title)
    : catalog_(catalog), destinations_(std::move(destinations)), retrieve_ae_title_(std::move(retrieve_ae_title)) {}

namespace {

// Candidate records, narrowed by the UID keys of the query where it has them; matching is done after.
struct Candidates {
    InstanceCatalog& catalog;
    const Query& query;

    std::vector<StudyRecord> studies() {
        const auto uids = uid_list(query, kStudyInstanceUid);
        if (!uids) return catalog.studies();
        std::vector<StudyRecord> out;
        append_found(out, *uids, [&](const std::string& uid) { return catalog.find_study(uid); });
        return out;
    }

    std::vector<SeriesRecord> series() {
        if (const auto uids = uid_list(query, kSeriesInstanceUid)) {
            std::vector<SeriesRecord> out;
            append_found(out, *uids, [&](const std::string& uid) { return catalog.find_series(uid); });
            return out;
        }
        const auto studies = uid_list(query, kStudyInstanceUid);
        if (!studies) return catalog.all_series();
        std::vector<SeriesRecord> out;
        for (const std::string& study : *studies)
            for (SeriesRecord& s : catalog.series_of_study(study)) out.push_back(std::move(s));
        return out;
    }

    std::vector<StoredInstance> instances() {
        if (const auto uids = uid_list(query, kSopInstanceUid)) {
            std::vector<StoredInstance> out;
            append_found(out, *uids, [&](const std::string& uid) { return catalog.find_instance(uid); });
            return out;
        }
        if (!uid_list(query, kSeriesInstanceUid) && !uid_list(query, kStudyInstanceUid)) return catalog.all_instances();
        std::vector<StoredInstance> out;
        for (const SeriesRecord& s : series())
            for (StoredInstance& i : catalog.instances_of_series(s.series_instance_uid)) out.push_back(std::move(i));
        return out;
    }
};

}  // namespace

void QueryHandler::find(const Query& query, const MatchSink& sink) {
    require_level_of_model(query);
    Candidates candidates{catalog_, query};
    std::vector<Entity> entities;
    if (query.level == QueryLevel::Patient) {
        entities = patients_of(catalog_.studies());
    } else if (query.level == QueryLevel::Study) {
        for (const StudyRecord& study : candidates.studies()) {
            Entity& e = entities.emplace_back();
            add_study(e, study);
            e[kStudyRelatedSeries] = std::to_string(study.series_count);
            e[kStudyRelatedInstances] = std::to_string(study.instance_count);
            if (asks_for(query, kModalitiesInStudy)) {
                std::vector<std::string> modalities;
                for (const SeriesRecord& s : catalog_.series_of_study(study.study_instance_uid))
                    if (!s.modality.empty() &&
                        std::find(modalities.begin(), modalities.end(), s.modality) == modalities.end())
                        modalities.push_back(s.modality);
                std::string joined;
                for (const std::string& m : modalities) joined += (joined.empty() ? "" : "\\") + m;
                e[kModalitiesInStudy] = joined;
            }
        }
    } else if (query.level == QueryLevel::Series) {
        std::map<std::string, std::optional<StudyRecord>> studies;  // each study read once
        for (const SeriesRecord& series : candidates.series()) {
            auto [it, fresh] = studies.try_emplace(series.study_instance_uid);
            if (fresh) it->second = catalog_.find_study(series.study_instance_uid);
            if (!it->second) continue;  // a series whose study row is gone: nothing consistent to return
            Entity& e = entities.emplace_back();
            add_study(e, *it->second);
            add_series(e, series);
            e[kSeriesRelatedInstances] = std::to_string(series.instance_count);
        }
    } else {
        for (const StoredInstance& instance : candidates.instances()) add_meta(entities.emplace_back(), instance.meta);
    }

    for (const Entity& entity : entities) {
        if (!entity_matches(query, entity)) continue;
        QueryMatch match;
        bool has_retrieve_ae = false;
        for (const QueryAttribute& key : query.keys) {
            if (is_binary(key.vr)) continue;
            const std::uint32_t tag = tag_of(key.group, key.element);
            std::string value;
            if (tag == kRetrieveAeTitle) {
                value = retrieve_ae_title_;
                has_retrieve_ae = true;
            } else if (const auto it = entity.find(tag); it != entity.end()) {
                value = it->second;
            }
            match.attributes.push_back({key.group, key.element, key.vr, std::move(value)});
        }
        match.attributes.push_back({0x0008, 0x0005, "CS", kMatchCharacterSet});
        if (!has_retrieve_ae) match.attributes.push_back({0x0008, 0x0054, "AE", retrieve_ae_title_});
        if (!sink(match)) return;
    }
}

std::vector<std::string> QueryHandler::retrieve_files(const Query& query) {
    require_level_of_model(query);
    const std::uint32_t unique = query.level == QueryLevel::Patient  ? kPatientId
                                 : query.level == QueryLevel::Study  ? kStudyInstanceUid
                                 : query.level == QueryLevel::Series ? kSeriesInstanceUid
                                                                     : kSopInstanceUid;
    const QueryAttribute* key = key_of(query, unique);
    if (!key || trim(key->value).empty()) {
        throw Error(ErrorCode::InvalidArgument, std::string("retrieve at level ") + level_name(query.level) +
                                                    " needs a value for its unique key (" +
                                                    (unique == kPatientId           ? "Patient ID"
                                                     : unique == kStudyInstanceUid  ? "Study Instance UID"
                                                     : unique == kSeriesInstanceUid ? "Series Instance UID"
                                                                                    : "SOP Instance UID") +
                                                    ")");
    }
    std::vector<StoredInstance> candidates;
    if (query.level == QueryLevel::Patient) {
        // A unique key names one patient: no pattern, no list (Patient ID has one value).
        const std::string patient = trim(key->value);
        if (patient.find_first_of("*?\\") != std::string::npos)
            throw Error(ErrorCode::InvalidArgument,
                        "retrieve at level PATIENT takes one Patient ID, not '" + patient + "'");
        for (const StudyRecord& study : catalog_.studies()) {
            if (study.patient_id != patient) continue;
            for (const SeriesRecord& series : catalog_.series_of_study(study.study_instance_uid))
                for (StoredInstance& i : catalog_.instances_of_series(series.series_instance_uid))
                    candidates.push_back(std::move(i));
        }
    } else {
        candidates = Candidates{catalog_, query}.instances();
    }
    std::vector<std::string> paths;
    for (const StoredInstance& instance : candidates) {
        Entity e;
        add_meta(e, instance.meta);
        if (entity_matches(query, e)) paths.push_back(instance.path);
    }
    return paths;
}

namespace {

// The C-MOVE destination resolved on this association's thread: the server resolves it right before it asks
// for the files of that C-MOVE, so a retrieve that finds one set is a C-MOVE, one that finds none a C-GET.
thread_local std::optional<std::string> t_move_destination;

std::string key_value(const Query& query, std::uint32_t tag) {
    const QueryAttribute* key = key_of(query, tag);
    return key ? key->value : std::string();
}

void audit_query(const Query& query, const char* how, const std::string& outcome, const std::string& detail) {
    audit({query.calling_ae, how, key_value(query, kStudyInstanceUid), key_value(query, kSeriesInstanceUid),
           query.peer_address, outcome, detail});
}

}  // namespace

void QueryHandler::on_find(const Query& query, const MatchSink& sink) {
    std::size_t matches = 0;
    try {
        find(query, [&](const QueryMatch& m) {
            ++matches;
            return sink(m);
        });
    } catch (const Error& e) {
        audit_query(query, "C-FIND", "refused", e.what());
        throw;
    }
    audit_query(query, "C-FIND", "success",
                std::string("level=") + level_name(query.level) + " matches=" + std::to_string(matches));
}

std::vector<std::string> QueryHandler::on_retrieve(const Query& query) {
    const std::optional<std::string> destination = std::exchange(t_move_destination, std::nullopt);
    try {
        return retrieve_files(query);
    } catch (const Error& e) {
        // The access is audited once: here when refused, by on_retrieve_finished when it went ahead.
        audit_query(query, destination ? "C-MOVE" : "C-GET", "refused",
                    e.what() + (destination ? " destination=" + *destination : std::string()));
        throw;
    }
}

void QueryHandler::on_retrieve_finished(const Query& query, const RetrieveOutcome& outcome) {
    const bool move = !outcome.move_destination.empty();
    const char* how = move ? "C-MOVE" : "C-GET";
    for (const RetrieveOutcome::Failure& f : outcome.failures) {
        log_warn("retrieve_instance_failed", {{"how", how},
                                              {"calling_ae", query.calling_ae},
                                              {"association", query.association_id},
                                              {"sop_instance_uid", f.sop_instance_uid},
                                              {"path", f.path},
                                              {"reason", f.reason}});
    }
    const std::size_t delivered = outcome.completed + outcome.warning;
    const bool whole = outcome.failed == 0 && !outcome.cancelled && outcome.broken.empty();
    const char* result = whole ? "success" : delivered == 0 ? "failure" : "partial";
    std::string detail = "instances=" + std::to_string(outcome.instances);
    if (!whole) {
        detail += " completed=" + std::to_string(outcome.completed) + " failed=" + std::to_string(outcome.failed) +
                  " warning=" + std::to_string(outcome.warning);
        if (outcome.cancelled) detail += " cancelled";
    }
    if (move) detail += " destination=" + outcome.move_destination;
    if (!outcome.broken.empty()) detail += " broken: " + outcome.broken;
    else if (!outcome.failures.empty()) detail += " first failure: " + outcome.failures.front().reason;
    audit_query(query, how, result, detail);
}

std::optional<MoveDestination> QueryHandler::resolve_move_destination(const std::string& ae_title) {
    std::optional<MoveDestination> found = move_destination(ae_title);
    t_move_destination = found ? std::optional<std::string>(ae_title) : std::nullopt;
    return found;
}

std::optional<MoveDestination> QueryHandler::move_destination(const std::string& ae_title) const {
    for (const auto& [name, destination] : destinations_)
        if (destination.ae_title == ae_title)
            return MoveDestination{destination.host, std::uint16_t(destination.port), destination.transfer_syntaxes,
                                   destination.tls, destination_config_key(name)};
    return std::nullopt;
}

}  // namespace scalestain
