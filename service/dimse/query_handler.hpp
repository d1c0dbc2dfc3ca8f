// Query/retrieve over the store's catalog, Study Root and Patient Root (Query::model): C-FIND matching
// (PS3.4 C.2.2.2) at the PATIENT (Patient Root only), STUDY, SERIES and IMAGE levels, the instance files a
// C-MOVE or C-GET asks for, and the destinations a C-MOVE may name. What the DICOM server's handlers
// delegate to; the network side is in dicom/.
//
// Attributes the catalog knows (matched and returned):
//   patient: Patient ID, Patient's Name, Number of Patient Related Studies / Series / Instances (a patient
//           is what the studies with one Patient ID share; its name is that of the first of them by UID)
//   study:  Study Instance UID, Patient ID, Patient's Name, Study Date, Study Time, Study Description,
//           Accession Number, Modalities in Study, Number of Study Related Series / Instances
//   series: Series Instance UID, Modality, Series Description, Series Number,
//           Number of Series Related Instances (and the study attributes)
//   image:  SOP Instance UID, SOP Class UID, Instance Number (and the study and series attributes)
// Under Patient Root the levels below PATIENT are those of Study Root: Patient ID, the unique key above,
// restricts them when given (hierarchical, C.4.1.2.1); left out it restricts nothing, as a Study, Series or
// SOP Instance UID names its entity alone (what getscu and movescu send when typed with a UID only).
// Matching: empty or "*" is universal; UI values are single UIDs or backslash-separated lists; DA, TM and DT
// take single values or ranges (A-B, -B, A-); other string VRs take '*' and '?' wildcards; Patient's Name
// (PN) compares case-insensitively, everything else case-sensitively; a multi-valued attribute (Modalities
// in Study) matches when one of its values does. Keys the catalog does not know are return keys: they
// never exclude a match and come back empty; keys of binary VRs (OB, OW, OF, OD, OL, OV, UN) and sequences are
// neither matched nor returned (a match never carries bulk data).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "dicom/net/dicom_server.hpp"
#include "dicom/net/query_types.hpp"
#include "service/forward/destination.hpp"
#include "service/store/instance_catalog.hpp"

namespace scalestain {

// The Specific Character Set declared in every match: names are returned as the bytes they were stored
// with, and UTF-8 covers the ASCII the identifying attributes of slides are in practice.
inline constexpr const char* kMatchCharacterSet = "ISO_IR 192";

// Whether `value` (one stored attribute value, possibly multi-valued with '\\') matches the query value
// `key` of VR `vr` under the rules above. Pure, thread-safe.
bool attribute_matches(const std::string& vr, const std::string& key, const std::string& value);

// The keys of `query` with a value (neither empty nor "*") that find() cannot match on at the query's level:
// keys the catalog does not know there, binary ones, sequences. They match everything; QIDO-RS names them
// in a Warning (PS3.18 8.3.4). Thread-safe.
std::vector<QueryAttribute> unmatched_keys(const Query& query);

class QueryHandler final : public FindHandler, public RetrieveHandler {
public:
    // Keeps a reference to `catalog`, which must outlive the handler. `destinations` are the C-MOVE
    // destinations (looked up by their ae_title); `retrieve_ae_title` is the AE title returned as Retrieve
    // AE Title (0008,0054), the daemon's own.
    QueryHandler(InstanceCatalog& catalog, std::map<std::string, Destination> destinations,
                 std::string retrieve_ae_title);

    // Every method is thread-safe (the catalog serialises its reads) and throws Error(Io) when the index
    // cannot be read.

    // Yields each matching study, series or instance through `sink`, stopping early when `sink` returns
    // false. Order: studies by UID, series by Series Number, instances by Instance Number; when the
    // query names a list of UIDs, in the order of that list. Each match holds
    // the query's keys with the entity's values, plus Specific Character Set and Retrieve AE Title, and
    // the counts when asked for; patients by Patient ID. Throws Error(InvalidArgument) for the PATIENT level
    // of a Study Root query.
    void find(const Query& query, const MatchSink& sink);

    // The absolute paths of the stored instances a C-MOVE or C-GET identifier names: every instance of the
    // studies of the patient (PATIENT, Patient Root only), of the matching studies (STUDY), series (SERIES)
    // or the matching instances (IMAGE), ordered as find() orders them. Throws Error(InvalidArgument) for the
    // PATIENT level of a Study Root query, when the unique key of the level (Patient ID, Study / Series /
    // SOP Instance UID) is absent or empty (a retrieve never means "everything"), or a Patient ID that is a
    // pattern or list.
    std::vector<std::string> retrieve_files(const Query& query);

    // Where the C-MOVE destination with AE title `ae_title` listens; nullopt when no configured
    // destination has that AE title (the server answers 0xA801).
    std::optional<MoveDestination> move_destination(const std::string& ae_title) const;

    // The DICOM server's FindHandler and RetrieveHandler: find(), retrieve_files(), move_destination(),
    // each access audited (service/common/audit.hpp) with the calling AE; DICOMweb calls the plain ones and
    // audits on its own.
    void on_find(const Query& query, const MatchSink& sink) override;
    // on_retrieve audits a refused retrieve; on_retrieve_finished one that went ahead, with outcome
    // "success" (every instance delivered), "partial" or "failure" (none delivered) and the counts, and logs
    // one event=retrieve_instance_failed line per instance that did not go out, naming it and why.
    std::vector<std::string> on_retrieve(const Query& query) override;
    std::optional<MoveDestination> resolve_move_destination(const std::string& ae_title) override;
    void on_retrieve_finished(const Query& query, const RetrieveOutcome& outcome) override;

private:
    InstanceCatalog& catalog_;
    std::map<std::string, Destination> destinations_;
    std::string retrieve_ae_title_;
};

}  // namespace scalestain
