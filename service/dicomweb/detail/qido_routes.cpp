#include "service/dicomweb/detail/qido_routes.hpp"

#include <algorithm>
#include <charconv>
#include <limits>
#include <map>

#include "dicom/core/dicom_json.hpp"
#include "pipeline/base/error.hpp"
#include "service/dicomweb/detail/web_common.hpp"
#include "service/http/query_string.hpp"
#include "service/store/instance_catalog.hpp"

namespace scalestain::dicomweb {
namespace {

using Level = QidoLevel;

// PS3.18 Table 6.7.1-2: the attributes each level returns by default (those the catalog does not know
// come back empty), and what includefield=all adds.
const std::vector<Attr> kStudyDefaults = {{0x0008, 0x0020, "DA"}, {0x0008, 0x0030, "TM"}, {0x0008, 0x0050, "SH"},
                                          {0x0008, 0x0061, "CS"}, {0x0008, 0x0090, "PN"}, {0x0010, 0x0010, "PN"},
                                          {0x0010, 0x0020, "LO"}, {0x0010, 0x0030, "DA"}, {0x0010, 0x0040, "CS"},
                                          kStudyInstanceUid,      {0x0020, 0x0010, "SH"}, {0x0020, 0x1206, "IS"},
                                          {0x0020, 0x1208, "IS"}};
const std::vector<Attr> kStudyAll = {{0x0008, 0x1030, "LO"}};
const std::vector<Attr> kSeriesDefaults = {{0x0008, 0x0060, "CS"}, {0x0008, 0x103E, "LO"}, {0x0020, 0x0011, "IS"},
                                           kSeriesInstanceUid,     {0x0020, 0x1209, "IS"}, {0x0040, 0x0244, "DA"},
                                           {0x0040, 0x0245, "TM"}, kStudyInstanceUid};
const std::vector<Attr> kInstanceDefaults = {kSopClassUid,           kSopInstanceUid,        {0x0020, 0x0013, "IS"},
                                             {0x0028, 0x0010, "US"}, {0x0028, 0x0011, "US"}, {0x0028, 0x0100, "US"},
                                             {0x0028, 0x0008, "IS"}, kStudyInstanceUid,      kSeriesInstanceUid};

struct QidoRequest {
    Query query;
    std::map<std::uint32_t, std::string> names;  // the matching keys as the query spells them, by tag
    std::size_t limit = std::numeric_limits<std::size_t>::max();
    std::size_t offset = 0;
};

std::size_t count_parameter(const std::string& name, const std::string& value, bool positive) {
    std::size_t n = 0;
    const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), n);
    if (value.empty() || ec != std::errc{} || end != value.data() + value.size() || (positive && n == 0))
        throw Error(ErrorCode::InvalidArgument,
                    name + " must be a " + (positive ? "positive" : "non-negative") + " number, got '" + value + "'");
    return n;
}

void add_key(Query& query, std::uint16_t group, std::uint16_t element, const std::string& vr, std::string value) {
    for (QueryAttribute& key : query.keys) {
        if (key.group == group && key.element == element) {
            // A repeated matching key: for UIDs, one more value of the list; otherwise the later one wins.
            if (!value.empty())
                key.value = (vr == "UI" && !key.value.empty()) ? key.value + "\\" + value : std::move(value);
            return;
        }
    }
    query.keys.push_back({group, element, vr, std::move(value)});
}

void add_return_key(Query& query, const Attr& a) { add_key(query, a.group, a.element, a.vr, ""); }

DictionaryTag attribute_of(const std::string& name) {
    if (name.find('.') != std::string::npos)
        throw Error(ErrorCode::InvalidArgument, "nested attribute '" + name + "' is not supported for matching");
    const auto tag = dictionary_tag(name);
    if (!tag) throw Error(ErrorCode::InvalidArgument, "unknown attribute '" + name + "'");
    return *tag;
}

QidoRequest qido_request(const HttpRequest& request, Level level) {
    QidoRequest q;
    q.query.level = level == Level::Study    ? QueryLevel::Study
                    : level == Level::Series ? QueryLevel::Series
                                             : QueryLevel::Image;
    q.query.calling_ae = "DICOMWEB";
    const auto& defaults = level == Level::Study    ? kStudyDefaults
                           : level == Level::Series ? kSeriesDefaults
                                                    : kInstanceDefaults;
    for (const Attr& a : defaults) add_return_key(q.query, a);
    if (level == Level::Instance) add_return_key(q.query, {0x0020, 0x000E, "UI"});
    for (const auto& [name, value] : parse_query(request.query)) {
        if (name == "limit") {
            q.limit = count_parameter(name, value, true);
        } else if (name == "offset") {
            q.offset = count_parameter(name, value, false);
        } else if (name == "fuzzymatching") {
            if (value != "true" && value != "false")
                throw Error(ErrorCode::InvalidArgument, "fuzzymatching must be true or false");
        } else if (name == "includefield") {
            std::size_t start = 0;
            while (start <= value.size()) {
                const std::size_t comma = value.find(',', start);
                const std::string field =
                    value.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
                start = comma == std::string::npos ? value.size() + 1 : comma + 1;
                if (field.empty()) continue;
                if (field == "all") {
                    for (const auto* set : {&kStudyDefaults, &kStudyAll, &kSeriesDefaults, &kInstanceDefaults}) {
                        if (set == &kSeriesDefaults && level == Level::Study) continue;
                        if (set == &kInstanceDefaults && level != Level::Instance) continue;
                        for (const Attr& a : *set) add_return_key(q.query, a);
                    }
                    continue;
                }
                const DictionaryTag tag = attribute_of(field);
                add_key(q.query, tag.group, tag.element, tag.vr, "");
            }
        } else {
            const DictionaryTag tag = attribute_of(name);
            std::string v = value;
            if (tag.vr == "UI") std::replace(v.begin(), v.end(), ',', '\\');
            q.names.emplace((std::uint32_t(tag.group) << 16) | tag.element, name);
            add_key(q.query, tag.group, tag.element, tag.vr, std::move(v));
        }
    }
    return q;
}

// PS3.18 8.3.4: the matching keys the search ignored (they match everything), named in a Warning so that
// a client knows its filter was not applied; empty when every key was matched on.
std::string ignored_keys_warning(const QidoRequest& q, const Base& base) {
    std::string names;
    for (const QueryAttribute& key : unmatched_keys(q.query)) {
        const auto it = q.names.find((std::uint32_t(key.group) << 16) | key.element);
        if (it == q.names.end()) continue;
        names += (names.empty() ? "" : ", ") + it->second;
    }
    if (names.empty()) return {};
    std::string text = "The following query keys are not supported and were not used for matching: " + names;
    std::replace(text.begin(), text.end(), '"', '\'');
    return "299 " + base.url + ": \"" + text + "\"";
}

std::string attr_value(const QueryMatch& match, const Attr& a) {
    for (const QueryAttribute& x : match.attributes)
        if (x.group == a.group && x.element == a.element) return x.value;
    return {};
}
}  // namespace

QidoRoutes::QidoRoutes(InstanceCatalog& catalog, std::string prefix)
    : catalog_(catalog), prefix_(std::move(prefix)), queries_(catalog, {}, "SCALESTAIN") {}

HttpResponse QidoRoutes::search(const HttpRequest& request, QidoLevel level) {
    QidoRequest q = qido_request(request, level);
    const auto param = [&](const char* name) -> const std::string* {
        const auto it = request.params.find(name);
        return it == request.params.end() ? nullptr : &it->second;
    };
    if (const std::string* study = param("study")) {
        if (!catalog_.find_study(*study)) return error(404, "not_found", "no study " + *study);
        add_key(q.query, 0x0020, 0x000D, "UI", *study);
    }
    if (const std::string* series = param("series")) {
        const auto found = catalog_.find_series(*series);
        if (!found || found->study_instance_uid != *param("study"))
            return error(404, "not_found", "no series " + *series + " in study " + *param("study"));
        add_key(q.query, 0x0020, 0x000E, "UI", *series);
    }
    const Base base = base_of(request, prefix_);
    nlohmann::ordered_json body = nlohmann::ordered_json::array();
    std::size_t seen = 0, sent = 0;
    queries_.find(q.query, [&](const QueryMatch& match) {
        if (seen++ < q.offset) return true;
        if (sent >= q.limit) return false;
        std::vector<JsonAttribute> attributes;
        for (const QueryAttribute& a : match.attributes) {
            if (a.group == 0x0008 && a.element == 0x0054) continue;  // Retrieve AE Title: a DIMSE notion
            attributes.push_back({a.group, a.element, a.vr, a.value});
        }
        const std::string study = attr_value(match, kStudyInstanceUid);
        std::string url = base.study(study);
        if (level != Level::Study) url = base.series(study, attr_value(match, kSeriesInstanceUid));
        if (level == Level::Instance)
            url = base.instance(study, attr_value(match, kSeriesInstanceUid), attr_value(match, kSopInstanceUid));
        attributes.push_back({0x0008, 0x1190, "UR", url});
        body.push_back(dicom_json_object(attributes));
        ++sent;
        return true;
    });
    HttpResponse r = dicom_json(body);
    if (std::string warning = ignored_keys_warning(q, base); !warning.empty())
        r.headers["Warning"] = std::move(warning);
    return r;
}

}  // namespace scalestain::dicomweb
