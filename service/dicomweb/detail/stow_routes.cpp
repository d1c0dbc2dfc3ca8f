#include "service/dicomweb/detail/stow_routes.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <vector>

#include "dicom/core/dicom_json.hpp"
#include "dicom/core/wsi_level.hpp"
#include "dicom/net/dimse_status.hpp"
#include "pipeline/base/error.hpp"
#include "service/common/audit.hpp"
#include "service/common/error_status.hpp"
#include "service/common/log.hpp"
#include "service/dicomweb/detail/web_common.hpp"
#include "service/dicomweb/multipart.hpp"
#include "service/dicomweb/multipart_stream.hpp"
#include "service/jobs/instance_intake.hpp"
#include "service/store/instance_store.hpp"

namespace scalestain::dicomweb {

StowRoutes::StowRoutes(InstanceStore& store, InstanceIntake& intake, std::string prefix)
    : store_(store), intake_(intake), prefix_(std::move(prefix)) {}

namespace {

// How much of a spooled body is read at a time: the parser holds this and a delimiter's length more.
constexpr std::size_t kReadChunkBytes = 256 * 1024;

// Feeds the request's body, held (body) or spooled (body_file), through `parser` in chunks.
void parse_body(const HttpRequest& request, MultipartStreamParser& parser) {
    if (request.body_file.empty()) {
        parser.feed(request.body);
    } else {
        std::ifstream in(request.body_file, std::ios::binary);
        // The file's path stays out of the answer: no server path in a response.
        if (!in) throw Error(ErrorCode::Io, "cannot read the spooled request body");
        std::vector<char> chunk(kReadChunkBytes);
        while (in && !parser.done()) {
            in.read(chunk.data(), std::streamsize(chunk.size()));
            parser.feed(std::string_view(chunk.data(), std::size_t(in.gcount())));
        }
        if (in.bad()) throw Error(ErrorCode::Io, "cannot read the spooled request body");
    }
    parser.finish();
}

// No byte of body, held or spooled (Content-Length: 0, a chunked body of no chunk, neither).
bool body_is_empty(const HttpRequest& request) {
    if (!request.body.empty()) return false;
    if (request.body_file.empty()) return true;
    std::error_code ec;
    return std::filesystem::file_size(request.body_file, ec) == 0 && !ec;
}

// The first pass: the body's structure, so that a malformed body is refused (400) before any part of it
// is stored, as when it was held whole.
struct CountParts final : MultipartSink {
    std::size_t parts = 0;
    void begin_part(std::map<std::string, std::string>) override { ++parts; }
    void part_data(std::string_view) override {}
    void end_part() override {}
};

// The second pass: each DICOM part's bytes straight into a temp file of the store, handed to `stored`
// once complete; a part of another type is skipped and handed over without a file.
class PartsToFiles final : public MultipartSink {
public:
    using Handler = std::function<void(const std::map<std::string, std::string>& headers, const std::string& temp,
                                       const std::string& write_error)>;
    PartsToFiles(InstanceStore& store, Handler handler) : store_(store), handler_(std::move(handler)) {}
    ~PartsToFiles() override { drop(); }  // a pass cut short leaves no part file behind

    void begin_part(std::map<std::string, std::string> headers) override {
        headers_ = std::move(headers);
        write_error_.clear();
        const auto ct = headers_.find("content-type");
        if (ct != headers_.end() && parse_media_type(ct->second).type != "application/dicom") return;
        temp_ = store_.new_temp_path();
        out_.open(temp_, std::ios::binary | std::ios::trunc);
        if (!out_) write_error_ = "cannot create " + temp_;
    }
    void part_data(std::string_view bytes) override {
        if (out_.is_open() && write_error_.empty() && !out_.write(bytes.data(), std::streamsize(bytes.size())))
            write_error_ = "cannot write " + temp_;
    }
    void end_part() override {
        if (out_.is_open()) {
            out_.close();
            if (!out_ && write_error_.empty()) write_error_ = "cannot write " + temp_;
        }
        std::string temp = std::move(temp_);
        temp_.clear();
        if (!write_error_.empty() && !temp.empty()) {
            std::error_code ignored;
            std::filesystem::remove(temp, ignored);
        }
        handler_(headers_, temp, write_error_);  // takes over the file
    }

private:
    void drop() noexcept {
        if (out_.is_open()) out_.close();
        if (temp_.empty()) return;
        std::error_code ignored;
        std::filesystem::remove(temp_, ignored);
    }

    InstanceStore& store_;
    Handler handler_;
    std::map<std::string, std::string> headers_;
    std::string temp_;  // the file of the DICOM part being read; empty when none
    std::ofstream out_;
    std::string write_error_;
};

}  // namespace

HttpResponse StowRoutes::store(const HttpRequest& request) {
    const auto type_it = request.headers.find("content-type");
    const MediaType type = parse_media_type(type_it == request.headers.end() ? "" : type_it->second);
    std::string part_type = type.param("type");
    std::transform(part_type.begin(), part_type.end(), part_type.begin(),
                   [](unsigned char c) { return char(std::tolower(c)); });
    if (type.type != "multipart/related" || (part_type != "application/dicom" && !part_type.empty()))
        return refused(HttpRefusal::UnsupportedMediaType,
                       "STOW-RS takes multipart/related; type=\"application/dicom\", got '" +
                           (type_it == request.headers.end() ? std::string() : type_it->second) + "'");
    if (body_is_empty(request))
        throw Error(ErrorCode::InvalidArgument,
                    "the request body is empty: STOW-RS takes a multipart/related body holding DICOM instances");
    {
        CountParts count;
        MultipartStreamParser structure(type.param("boundary"), count);
        parse_body(request, structure);
        if (count.parts == 0) throw Error(ErrorCode::InvalidArgument, "the multipart body holds no instance");
    }
    const auto study_param = request.params.find("study");
    const Base base = base_of(request, prefix_);
    nlohmann::ordered_json referenced = nlohmann::ordered_json::array(), failed = nlohmann::ordered_json::array();
    std::size_t stored = 0, refused = 0;
    std::string study_of_response;
    const auto store_part = [&](const std::map<std::string, std::string>& headers, const std::string& temp,
                                const std::string& write_error) {
        const auto ct = headers.find("content-type");
        std::string sop_class, sop_instance;
        std::uint16_t reason = 0;
        std::string why;
        if (temp.empty() && write_error.empty()) {
            reason = 0xC000;  // cannot understand: not a DICOM part
            why = "part of type " + ct->second;
        } else {
            try {
                if (!write_error.empty()) throw Error(ErrorCode::Io, write_error);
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
                    const auto audit_outcome = [&](std::string_view outcome) {
                        audit({request.principal, "STOW", meta.study_instance_uid, meta.series_instance_uid,
                               request.client, outcome, meta.sop_instance_uid});
                    };
                    IntakeResult result;
                    try {
                        // The client the router's forwarding step decided on, never a header as sent.
                        result = intake_.receive(temp, IntakeSource{"STOW-RS", request.client, 0},
                                                 kVlWholeSlideMicroscopySopClass);
                    } catch (const InstanceConflict&) {
                        // Kept in conflicts/ though refused, as by C-STORE; its Failure Reason is below.
                        audit_outcome("conflict");
                        throw;
                    }
                    audit_outcome(result.outcome);
                    study_of_response = meta.study_instance_uid;
                    const std::string url =
                        base.instance(meta.study_instance_uid, meta.series_instance_uid, meta.sop_instance_uid);
                    referenced.push_back(dicom_json_object({{0x0008, 0x1150, "UI", sop_class},
                                                            {0x0008, 0x1155, "UI", sop_instance},
                                                            {0x0008, 0x1190, "UR", url}}));
                    ++stored;
                    return;
                }
            } catch (const Error& e) {
                reason = store_status_of(e).code;  // the C-STORE status of the same refusal
                why = e.what();
            }
        }
        log_warn("stow_refused", {{"sop", sop_instance}, {"reason", int(reason)}, {"why", why}});
        failed.push_back(dicom_json_object({{0x0008, 0x1150, "UI", sop_class},
                                            {0x0008, 0x1155, "UI", sop_instance},
                                            {0x0008, 0x1197, "US", std::to_string(reason)}}));
        ++refused;
    };
    {
        PartsToFiles files(store_, store_part);
        MultipartStreamParser parts(type.param("boundary"), files);
        parse_body(request, parts);
    }
    // Retrieve URL, Failed SOP Sequence, Referenced SOP Sequence: in tag order, each only when it has content.
    nlohmann::ordered_json body = nlohmann::ordered_json::object();
    if (!study_of_response.empty())
        body["00081190"] = {{"vr", "UR"}, {"Value", nlohmann::ordered_json::array({base.study(study_of_response)})}};
    if (refused) body["00081198"] = {{"vr", "SQ"}, {"Value", std::move(failed)}};
    if (stored) body["00081199"] = {{"vr", "SQ"}, {"Value", std::move(referenced)}};
    HttpResponse r = dicom_json(body);
    r.status = refused == 0 ? 200 : stored == 0 ? 409 : 202;
    return r;
}

}  // namespace scalestain::dicomweb
