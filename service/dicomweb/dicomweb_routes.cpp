#include "service/dicomweb/dicomweb_routes.hpp"

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <list>
#include <memory>
#include <mutex>
#include <set>
#include <unordered_map>

#include "dicom/core/dicom_json.hpp"
#include "dicom/core/wsi_level.hpp"
#include "dicom/net/dimse_status.hpp"
#include "dicom/read/instance_frames.hpp"
#include "pipeline/error.hpp"
#include "service/common/audit.hpp"
#include "service/common/error_status.hpp"
#include "service/common/log.hpp"
#include "service/http/cors.hpp"
#include "service/http/query_string.hpp"
#include "service/dicomweb/multipart.hpp"
#include "service/dimse/query_handler.hpp"
#include "service/jobs/instance_intake.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/store/instance_store.hpp"

namespace scalestain {
namespace {

constexpr const char* kDicomJson = "application/dicom+json";
constexpr const char* kExplicitLittle = "1.2.840.10008.1.2.1";
constexpr const char* kImmutable = "public, max-age=31536000, immutable";
constexpr const char* kBoundary = "scalestain-dicomweb-6b1f0e2a";
constexpr std::uint64_t kMaxBulkDataBytes = 256ull << 20;

// ------------------------------------------------------------------------------------------ attributes

struct Attr {
    std::uint16_t group, element;
    const char* vr;
};

constexpr Attr kStudyInstanceUid{0x0020, 0x000D, "UI"};
constexpr Attr kSeriesInstanceUid{0x0020, 0x000E, "UI"};
constexpr Attr kSopInstanceUid{0x0008, 0x0018, "UI"};
constexpr Attr kSopClassUid{0x0008, 0x0016, "UI"};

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

struct Base {
    std::string url;  // "http://host:port/dicom-web"
    std::string study(const std::string& s) const { return url + "/studies/" + s; }
    std::string series(const std::string& s, const std::string& x) const { return study(s) + "/series/" + x; }
    std::string instance(const std::string& s, const std::string& x, const std::string& i) const {
        return series(s, x) + "/instances/" + i;
    }
};

Base base_of(const HttpRequest& request, const std::string& prefix) {
    const auto host = request.headers.find("host");
    if (host == request.headers.end() || host->second.empty()) return Base{prefix};
    const auto proto = request.headers.find("x-forwarded-proto");
    return Base{(proto != request.headers.end() ? proto->second : std::string("http")) + "://" + host->second + prefix};
}

HttpResponse error(int status, std::string_view code, const std::string& message) {
    return HttpResponse::json(status, http_error_body(code, message));
}

HttpResponse dicom_json(std::string body) {
    HttpResponse r;
    r.content_type = kDicomJson;
    r.body = std::move(body);
    return r;
}

// A 304 when the request's If-None-Match names `etag`, else nullopt.
bool not_modified(const HttpRequest& request, const std::string& etag) {
    const auto it = request.headers.find("if-none-match");
    return it != request.headers.end() &&
           (it->second == etag || it->second == "*" || it->second.find(etag) != std::string::npos);
}

// ------------------------------------------------------------------------------------------ QIDO-RS

enum class Level { Study, Series, Instance };

struct QidoRequest {
    Query query;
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
            add_key(q.query, tag.group, tag.element, tag.vr, std::move(v));
        }
    }
    return q;
}

std::string attr_value(const QueryMatch& match, const Attr& a) {
    for (const QueryAttribute& x : match.attributes)
        if (x.group == a.group && x.element == a.element) return x.value;
    return {};
}

// ------------------------------------------------------------------------------------------ frames

// The open instances of recent frame reads, so that a viewer's tile requests do not reopen the file.
class FramesCache {
public:
    explicit FramesCache(std::size_t capacity) : capacity_(std::max<std::size_t>(capacity, 1)) {}

    std::shared_ptr<InstanceFrames> get(const std::string& path) {
        {
            std::lock_guard lock(mutex_);
            const auto it = map_.find(path);
            if (it != map_.end()) {
                order_.splice(order_.begin(), order_, it->second.second);
                return it->second.first;
            }
        }
        auto frames = std::make_shared<InstanceFrames>(path);  // opened outside the lock
        std::lock_guard lock(mutex_);
        if (map_.count(path)) return map_[path].first;
        order_.push_front(path);
        map_[path] = {frames, order_.begin()};
        while (map_.size() > capacity_) {
            map_.erase(order_.back());
            order_.pop_back();
        }
        return frames;
    }

private:
    std::size_t capacity_;
    std::mutex mutex_;
    std::list<std::string> order_;
    std::unordered_map<std::string, std::pair<std::shared_ptr<InstanceFrames>, std::list<std::string>::iterator>> map_;
};

// The media type of a transfer syntax's frames in a multipart response (PS3.18 Table 8.7.3-2).
std::string frame_media_type(const std::string& ts) {
    if (ts == "1.2.840.10008.1.2.4.50" || ts == "1.2.840.10008.1.2.4.51" || ts == "1.2.840.10008.1.2.4.57" ||
        ts == "1.2.840.10008.1.2.4.70")
        return "image/jpeg";
    if (ts == "1.2.840.10008.1.2.4.80" || ts == "1.2.840.10008.1.2.4.81") return "image/jls";
    if (ts == "1.2.840.10008.1.2.4.90" || ts == "1.2.840.10008.1.2.4.91") return "image/jp2";
    if (ts == "1.2.840.10008.1.2.4.92" || ts == "1.2.840.10008.1.2.4.93") return "image/jpx";
    if (ts == "1.2.840.10008.1.2.5") return "image/dicom-rle";
    return "application/octet-stream";
}

struct FrameChoice {
    bool decode = false;
    std::string media_type;       // of each part
    std::string transfer_syntax;  // of each part
};

// What the Accept header allows for frames stored in `stored_ts`; nullopt when nothing (406).
std::optional<FrameChoice> choose_frames(const std::string& accept, const std::string& stored_ts, bool encapsulated) {
    const std::string stored_type = encapsulated ? frame_media_type(stored_ts) : "application/octet-stream";
    for (const MediaType& range : parse_accept(accept)) {
        if (range.q <= 0) continue;
        std::string type = range.type;
        std::string ts = range.param("transfer-syntax");
        if (type == "multipart/related") {
            type = range.param("type");
            if (type.empty()) type = "*/*";
            std::transform(type.begin(), type.end(), type.begin(),
                           [](unsigned char c) { return char(std::tolower(c)); });
        }
        if (type == "*/*" || type == "*") return FrameChoice{false, stored_type, stored_ts};
        if (type == "application/octet-stream") {
            if (ts == "*" || ts == stored_ts) return FrameChoice{false, "application/octet-stream", stored_ts};
            if (ts.empty() || ts == kExplicitLittle)
                return FrameChoice{encapsulated, "application/octet-stream", kExplicitLittle};
            continue;
        }
        if (type == stored_type || (type == "image/jpx" && stored_type == "image/jp2") || type == "image/*") {
            if (ts.empty() || ts == "*" || ts == stored_ts) return FrameChoice{false, stored_type, stored_ts};
        }
    }
    return std::nullopt;
}

std::vector<int> frame_list(const std::string& text) {
    std::vector<int> frames;
    std::size_t start = 0;
    while (start <= text.size()) {
        const std::size_t comma = text.find(',', start);
        const std::string one = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
        start = comma == std::string::npos ? text.size() + 1 : comma + 1;
        int n = 0;
        const auto [end, ec] = std::from_chars(one.data(), one.data() + one.size(), n);
        if (one.empty() || ec != std::errc{} || end != one.data() + one.size() || n < 1)
            throw Error(ErrorCode::InvalidArgument,
                        "frame list '" + text + "' must be positive numbers separated by ','");
        frames.push_back(n);
    }
    return frames;
}

// ------------------------------------------------------------------------------------------ the service

class DicomWeb {
public:
    DicomWeb(InstanceCatalog& catalog, InstanceStore* store, InstanceIntake* intake, DicomWebOptions options)
        : catalog_(catalog),
          store_(store),
          intake_(intake),
          options_(std::move(options)),
          queries_(catalog, {}, "SCALESTAIN"),
          frames_(options_.max_cached_instances) {}

    const DicomWebOptions& options() const { return options_; }
    bool stow_offered() const { return store_ && intake_; }

    HttpResponse qido(const HttpRequest& request, Level level) {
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
        const Base base = base_of(request, options_.prefix);
        std::string body = "[";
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
            body += (sent ? "," : "") + dicom_json_object(attributes);
            ++sent;
            return true;
        });
        body += "]";
        return dicom_json(std::move(body));
    }

    // The instances a metadata or frames request names, after checking that they exist where named.
    std::vector<StoredInstance> instances_named(const HttpRequest& request) {
        const std::string& study = request.params.at("study");
        const auto p = [&](const char* name) -> const std::string* {
            const auto it = request.params.find(name);
            return it == request.params.end() ? nullptr : &it->second;
        };
        if (const std::string* sop = p("instance")) {
            auto found = catalog_.find_instance(*sop);
            if (!found || found->meta.series_instance_uid != *p("series") || found->meta.study_instance_uid != study)
                throw Error(ErrorCode::NotFound,
                            "no instance " + *sop + " in series " + *p("series") + " of study " + study);
            return {std::move(*found)};
        }
        std::vector<SeriesRecord> series;
        if (const std::string* x = p("series")) {
            auto found = catalog_.find_series(*x);
            if (!found || found->study_instance_uid != study)
                throw Error(ErrorCode::NotFound, "no series " + *x + " in study " + study);
            series.push_back(std::move(*found));
        } else {
            if (!catalog_.find_study(study)) throw Error(ErrorCode::NotFound, "no study " + study);
            series = catalog_.series_of_study(study);
        }
        std::vector<StoredInstance> out;
        for (const SeriesRecord& s : series)
            for (StoredInstance& i : catalog_.instances_of_series(s.series_instance_uid)) out.push_back(std::move(i));
        return out;
    }

    HttpResponse metadata(const HttpRequest& request) {
        const std::vector<StoredInstance> instances = instances_named(request);
        std::string etag_source;
        for (const StoredInstance& i : instances) etag_source += i.sha256;
        const std::string etag =
            "\"" +
            (instances.size() == 1 ? instances[0].sha256 : std::to_string(std::hash<std::string>{}(etag_source))) +
            "-m\"";
        const bool single = request.params.count("instance") > 0;
        HttpResponse r;
        if (not_modified(request, etag)) {
            r.status = 304;
        } else {
            const Base base = base_of(request, options_.prefix);
            std::string body = "[";
            for (std::size_t n = 0; n < instances.size(); ++n) {
                const InstanceMeta& m = instances[n].meta;
                const std::string uri = base.instance(m.study_instance_uid, m.series_instance_uid, m.sop_instance_uid) +
                                        "/bulkdata/7FE00010";
                body += (n ? "," : "") + dicom_json_of_file(instances[n].path, uri);
            }
            r = dicom_json(body + "]");
        }
        r.headers["ETag"] = etag;
        // An instance never changes; a series or study may get more instances, so those revalidate.
        r.headers["Cache-Control"] = single ? kImmutable : "no-cache";
        return r;
    }

    // The Pixel Data of the metadata's BulkDataURI: every frame, as the frames resource sends them. Held
    // in memory like every answer, so only for instances up to kMaxBulkDataBytes; larger ones by frames.
    HttpResponse pixel_data(const HttpRequest& request) {
        if (request.params.at("tag") != "7FE00010")
            throw Error(ErrorCode::NotFound,
                        "no bulk data " + request.params.at("tag") + " (only Pixel Data, 7FE00010)");
        const std::vector<StoredInstance> found = instances_named(request);
        if (found.front().size_bytes > kMaxBulkDataBytes)
            throw Error(ErrorCode::InvalidArgument, "the instance has " + std::to_string(found.front().size_bytes) +
                                                        " bytes: retrieve its pixel data by frames");
        const int n = frames_.get(found.front().path)->number_of_frames();
        std::string list;
        for (int i = 1; i <= n; ++i) list += (i > 1 ? "," : "") + std::to_string(i);
        HttpRequest all = request;
        all.params["frames"] = list;
        return frames(all);
    }

    HttpResponse frames(const HttpRequest& request) {
        const std::vector<StoredInstance> found = instances_named(request);
        const StoredInstance& instance = found.front();
        const std::vector<int> numbers = frame_list(request.params.at("frames"));
        const std::shared_ptr<InstanceFrames> source = frames_.get(instance.path);
        for (const int n : numbers)
            if (n > source->number_of_frames())
                throw Error(ErrorCode::NotFound, "frame " + std::to_string(n) + " of an instance of " +
                                                     std::to_string(source->number_of_frames()) + " frames");
        const auto accept_it = request.headers.find("accept");
        const std::string accept = accept_it == request.headers.end() ? std::string() : accept_it->second;
        const auto choice = choose_frames(accept, source->transfer_syntax_uid(), source->encapsulated());
        if (!choice)
            return error(406, "not_acceptable",
                         "frames are stored as " + source->transfer_syntax_uid() +
                             "; accept transfer-syntax=* or that syntax, or application/octet-stream (" +
                             kExplicitLittle + ")");
        const std::string etag =
            "\"" + instance.sha256 + "-" + request.params.at("frames") + "-" + choice->transfer_syntax + "\"";
        const std::string part_type = choice->media_type + "; transfer-syntax=" + choice->transfer_syntax;
        HttpResponse r;
        if (not_modified(request, etag)) {
            r.status = 304;
        } else {
            const Base base = base_of(request, options_.prefix);
            const InstanceMeta& m = instance.meta;
            const std::string url =
                base.instance(m.study_instance_uid, m.series_instance_uid, m.sop_instance_uid) + "/frames/";
            for (const int n : numbers) {
                const std::vector<std::uint8_t> bytes =
                    choice->decode ? source->decoded_frame(n) : source->stored_frame(n);
                append_part(r.body, kBoundary, part_type, url + std::to_string(n),
                            std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
            }
            close_multipart(r.body, kBoundary);
        }
        r.content_type = "multipart/related; type=\"" + choice->media_type +
                         "\"; transfer-syntax=" + choice->transfer_syntax + "; boundary=" + kBoundary;
        r.headers["ETag"] = etag;
        r.headers["Cache-Control"] = kImmutable;
        r.headers["Vary"] = "Accept";
        return r;
    }

    HttpResponse stow(const HttpRequest& request) {
        const auto type_it = request.headers.find("content-type");
        const MediaType type = parse_media_type(type_it == request.headers.end() ? "" : type_it->second);
        std::string part_type = type.param("type");
        std::transform(part_type.begin(), part_type.end(), part_type.begin(),
                       [](unsigned char c) { return char(std::tolower(c)); });
        if (type.type != "multipart/related" || (part_type != "application/dicom" && !part_type.empty()))
            return error(415, "unsupported_media_type",
                         "STOW-RS takes multipart/related; type=\"application/dicom\", got '" +
                             (type_it == request.headers.end() ? std::string() : type_it->second) + "'");
        const std::vector<MultipartPart> parts = parse_multipart(request.body, type.param("boundary"));
        if (parts.empty()) throw Error(ErrorCode::InvalidArgument, "the multipart body holds no instance");
        const auto study_param = request.params.find("study");
        const Base base = base_of(request, options_.prefix);
        std::string referenced, failed;
        std::size_t stored = 0, refused = 0;
        std::string study_of_response;
        for (const MultipartPart& part : parts) {
            const auto ct = part.headers.find("content-type");
            std::string sop_class, sop_instance;
            std::uint16_t reason = 0;
            std::string why;
            if (ct != part.headers.end() && parse_media_type(ct->second).type != "application/dicom") {
                reason = 0xC000;  // cannot understand: not a DICOM part
                why = "part of type " + ct->second;
            } else {
                const std::string temp = store_->new_temp_path();
                try {
                    {
                        std::ofstream out(temp, std::ios::binary | std::ios::trunc);
                        out.write(part.body.data(), std::streamsize(part.body.size()));
                        out.close();
                        if (!out) throw Error(ErrorCode::Io, "cannot write " + temp);
                    }
                    InstanceMeta meta;
                    try {
                        meta = read_instance_meta(temp);
                    } catch (const Error&) {
                        std::error_code ignored;
                        std::filesystem::remove(temp, ignored);
                        throw;
                    }
                    sop_class = meta.sop_class_uid;
                    sop_instance = meta.sop_instance_uid;
                    if (study_param != request.params.end() && meta.study_instance_uid != study_param->second) {
                        std::error_code ignored;
                        std::filesystem::remove(temp, ignored);
                        reason = 0xA900;
                        why = "Study Instance UID " + meta.study_instance_uid + " is not the study posted to";
                    } else {
                        const IntakeResult result =
                            intake_->receive(temp,
                                             IntakeSource{"STOW-RS",
                                                          request.headers.count("x-forwarded-for")
                                                              ? request.headers.at("x-forwarded-for")
                                                              : "http",
                                                          0},
                                             kVlWholeSlideMicroscopySopClass);
                        audit({request.principal, "STOW", meta.study_instance_uid, meta.series_instance_uid,
                               request.client, result.outcome, meta.sop_instance_uid});
                        if (std::string(result.outcome) == "conflict") {
                            reason = 0x0111;  // duplicate SOP Instance with other content
                            why = "another instance is stored under this SOP Instance UID";
                        } else {
                            study_of_response = meta.study_instance_uid;
                            const std::string url =
                                base.instance(meta.study_instance_uid, meta.series_instance_uid, meta.sop_instance_uid);
                            referenced += (stored ? "," : "") + dicom_json_object({{0x0008, 0x1150, "UI", sop_class},
                                                                                   {0x0008, 0x1155, "UI", sop_instance},
                                                                                   {0x0008, 0x1190, "UR", url}});
                            ++stored;
                            continue;
                        }
                    }
                } catch (const Error& e) {
                    reason = store_status_of(e).code;  // the C-STORE status of the same refusal
                    why = e.what();
                }
            }
            log_warn("stow_refused", {{"sop", sop_instance}, {"reason", int(reason)}, {"why", why}});
            failed += (refused ? "," : "") + dicom_json_object({{0x0008, 0x1150, "UI", sop_class},
                                                                {0x0008, 0x1155, "UI", sop_instance},
                                                                {0x0008, 0x1197, "US", std::to_string(reason)}});
            ++refused;
        }
        std::string body = "{";
        if (!study_of_response.empty())
            body += "\"00081190\":{\"vr\":\"UR\",\"Value\":[" + json_string(base.study(study_of_response)) + "]}";
        if (refused)
            body += std::string(body.size() > 1 ? "," : "") + "\"00081198\":{\"vr\":\"SQ\",\"Value\":[" + failed + "]}";
        if (stored)
            body +=
                std::string(body.size() > 1 ? "," : "") + "\"00081199\":{\"vr\":\"SQ\",\"Value\":[" + referenced + "]}";
        body += "}";
        HttpResponse r = dicom_json(std::move(body));
        r.status = refused == 0 ? 200 : stored == 0 ? 409 : 202;
        return r;
    }

private:
    static std::string json_string(const std::string& s) {
        std::string out = "\"";
        for (const char c : s) {
            if (c == '"' || c == '\\') out += '\\';
            out += c;
        }
        return out + "\"";
    }

    InstanceCatalog& catalog_;
    InstanceStore* store_;
    InstanceIntake* intake_;
    DicomWebOptions options_;
    QueryHandler queries_;
    FramesCache frames_;
};

// ------------------------------------------------------------------------------------------ audit

// The audit line of a QIDO-RS or WADO-RS request: the study and series its path names, else those its
// query matches on (QIDO: StudyInstanceUID / 0020000D, SeriesInstanceUID / 0020000E).
void audit_read(const char* how, const HttpRequest& request, int status) {
    const auto named = [&](const char* param, const char* keyword, const char* tag) {
        if (const auto it = request.params.find(param); it != request.params.end()) return it->second;
        for (const auto& [key, value] : parse_query(request.query))
            if (key == keyword || key == tag) return value;
        return std::string();
    };
    const std::string study = named("study", "StudyInstanceUID", "0020000D");
    const std::string series = named("series", "SeriesInstanceUID", "0020000E");
    const std::string instance = request.params.count("instance") ? request.params.at("instance") : std::string();
    audit({request.principal, how, study, series, request.client, std::to_string(status), instance});
}

}  // namespace

void add_dicomweb_routes(HttpRouter& router, InstanceCatalog& catalog, InstanceStore* store, InstanceIntake* intake,
                         DicomWebOptions options) {
    auto web = std::make_shared<DicomWeb>(catalog, store, intake, std::move(options));
    const std::string& prefix = web->options().prefix;
    // Every answer, errors included, goes through here: PS3.18 statuses and the CORS headers.
    // Reads are audited here, one line per request; STOW-RS audits each instance it stores (`how` empty).
    const auto wrap = [web](const char* how, auto handler) {
        return [web, how, handler](const HttpRequest& request) {
            HttpResponse response;
            try {
                response = handler(*web, request);
            } catch (const Error& e) {
                response = error(http_status(e.code()), to_string(e.code()), e.what());
            } catch (const std::exception& e) {
                response = error(500, "internal", e.what());
            }
            add_cors(web->options().cors_origins, request, response);
            if (*how) audit_read(how, request, response.status);
            return response;
        };
    };
    const auto preflight = [web](const std::string& methods) {
        return [web, methods](const HttpRequest& request) {
            HttpResponse response;
            response.status = 204;
            response.headers["Allow"] = methods;
            add_cors(web->options().cors_origins, request, response);
            if (response.headers.count("Access-Control-Allow-Origin")) {
                response.headers["Access-Control-Allow-Methods"] = methods;
                const auto asked = request.headers.find("access-control-request-headers");
                response.headers["Access-Control-Allow-Headers"] =
                    asked != request.headers.end() ? asked->second
                                                   : "Accept, Content-Type, If-None-Match, Authorization";
                response.headers["Access-Control-Max-Age"] = "600";
            }
            return response;
        };
    };
    struct Qido {
        const char* pattern;
        Level level;
    };
    const Qido qidos[] = {{"/studies", Level::Study},
                          {"/studies/{study}/series", Level::Series},
                          {"/studies/{study}/series/{series}/instances", Level::Instance},
                          {"/series", Level::Series},
                          {"/instances", Level::Instance},
                          {"/studies/{study}/instances", Level::Instance}};
    for (const Qido& q : qidos) {
        const Level level = q.level;
        router.add("GET", prefix + q.pattern,
                   wrap("QIDO", [level](DicomWeb& w, const HttpRequest& r) { return w.qido(r, level); }));
        const bool post = std::string(q.pattern) == "/studies" && web->stow_offered();
        router.add("OPTIONS", prefix + q.pattern, preflight(post ? "GET, HEAD, POST, OPTIONS" : "GET, HEAD, OPTIONS"));
    }
    for (const char* pattern : {"/studies/{study}/metadata", "/studies/{study}/series/{series}/metadata",
                                "/studies/{study}/series/{series}/instances/{instance}/metadata"}) {
        router.add("GET", prefix + pattern,
                   wrap("WADO", [](DicomWeb& w, const HttpRequest& r) { return w.metadata(r); }));
        router.add("OPTIONS", prefix + pattern, preflight("GET, HEAD, OPTIONS"));
    }
    const std::string frames = prefix + "/studies/{study}/series/{series}/instances/{instance}/frames/{frames}";
    router.add("GET", frames, wrap("WADO", [](DicomWeb& w, const HttpRequest& r) { return w.frames(r); }));
    router.add("OPTIONS", frames, preflight("GET, HEAD, OPTIONS"));
    const std::string bulk = prefix + "/studies/{study}/series/{series}/instances/{instance}/bulkdata/{tag}";
    router.add("GET", bulk, wrap("WADO", [](DicomWeb& w, const HttpRequest& r) { return w.pixel_data(r); }));
    router.add("OPTIONS", bulk, preflight("GET, HEAD, OPTIONS"));
    if (web->stow_offered()) {
        router.add("POST", prefix + "/studies", wrap("", [](DicomWeb& w, const HttpRequest& r) { return w.stow(r); }));
        router.add("POST", prefix + "/studies/{study}",
                   wrap("", [](DicomWeb& w, const HttpRequest& r) { return w.stow(r); }));
        router.add("OPTIONS", prefix + "/studies/{study}", preflight("POST, OPTIONS"));
    }
}

}  // namespace scalestain
