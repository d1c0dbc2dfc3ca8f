// The plain types of query/retrieve (Study Root and Patient Root) as the DICOM server hands them to its handlers: a
// query identifier, its matches, and where a C-MOVE destination listens. No DCMTK here, so that the matching code
// (service/dimse/query_handler.hpp) depends on these alone.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/base/tls_settings.hpp"

namespace scalestain {

enum class QueryLevel { Patient, Study, Series, Image };

// The query/retrieve information model of the SOP class a request came in (PS3.4 C.3): Study Root has no
// PATIENT level; under Patient Root every level below PATIENT sits under a patient, Patient ID its unique
// key.
enum class QueryModel { StudyRoot, PatientRoot };

// The Query/Retrieve Level's value: "PATIENT", "STUDY", "SERIES", "IMAGE".
constexpr const char* level_name(QueryLevel level) noexcept {
    switch (level) {
        case QueryLevel::Patient:
            return "PATIENT";
        case QueryLevel::Study:
            return "STUDY";
        case QueryLevel::Series:
            return "SERIES";
        case QueryLevel::Image:
            return "IMAGE";
    }
    return "STUDY";
}

// One attribute of a query identifier or of a match, in DICOM string form (multiple values joined by
// '\\'; dates as YYYYMMDD, ranges as "A-B", wildcards '*' and '?' as in PS3.4 C.2.2.2). An empty value in a
// query is a return key (universal match).
struct QueryAttribute {
    std::uint16_t group = 0, element = 0;
    std::string vr;  // two letters, "PN", "DA", "UI", ...
    std::string value;
    friend bool operator==(const QueryAttribute&, const QueryAttribute&) = default;
};

struct Query {
    QueryLevel level = QueryLevel::Study;
    std::vector<QueryAttribute> keys;  // the identifier without Query/Retrieve Level
    std::string calling_ae;
    std::uint64_t association_id = 0;
    std::string peer_address;  // the peer's IP address, for the audit
    QueryModel model = QueryModel::StudyRoot;
};

// A matching entity: the attributes to return (normally the requested keys with values filled in).
// The server adds Query/Retrieve Level itself.
struct QueryMatch {
    std::vector<QueryAttribute> attributes;
};

// Called by the handler once per match; returns false when the peer cancelled (C-CANCEL) or the
// association failed, after which the handler should stop and return.
using MatchSink = std::function<bool(const QueryMatch&)>;

struct MoveDestination {
    std::string host;
    std::uint16_t port = 0;
    std::vector<std::string> transfer_syntaxes;  // to propose, most wanted first; empty: the default
    std::optional<TlsSettings> tls;              // DICOM TLS to it (StoreScuConfig::tls); nullopt: plain
    std::string tls_config_key;                  // where `tls` is configured, for errors
};

}  // namespace scalestain
