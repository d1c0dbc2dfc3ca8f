#include "service/dicomweb/detail/wado_routes.hpp"

#include <functional>
#include <memory>
#include <numeric>

#include "dicom/core/dicom_json.hpp"
#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/base/error.hpp"
#include "service/dicomweb/detail/picture.hpp"
#include "service/dicomweb/detail/frame_cache.hpp"
#include "service/dicomweb/detail/frame_negotiation.hpp"
#include "service/dicomweb/detail/instance_negotiation.hpp"
#include "service/dicomweb/detail/instance_parts.hpp"
#include "service/dicomweb/detail/web_common.hpp"
#include "service/dicomweb/multipart.hpp"
#include "service/store/instance_catalog.hpp"

namespace scalestain::dicomweb {

namespace {

// Frame `n` coded as chosen: the samples are re-encoded as they are (no palette, no inversion).
std::vector<std::uint8_t> frame_bytes(InstanceFrames& source, int n, FrameCoding coding) {
    if (coding == FrameCoding::Stored) return source.stored_frame(n);
    std::vector<std::uint8_t> samples = source.decoded_frame(n);
    if (coding == FrameCoding::Native) return samples;
    const Picture p = frame_picture(samples, source.columns(), source.rows(), source.samples_per_pixel(),
                                    source.bits_allocated(), "");
    if (coding == FrameCoding::JpegBaseline) return encode_picture(p, PictureType::Jpeg, 90);
    return p.colour ? encode_j2k(p.rgb.view()) : encode_j2k(p.gray.view());
}

// The multipart body of frames `numbers`, made one part per call as the server sends it: a stored frame is
// read from the file, a transcoded one decoded and encoded, only when its turn comes, so that the answer's
// size never sits in memory. The closing delimiter last, then "" (the end).
std::function<std::string()> frame_parts(std::shared_ptr<InstanceFrames> source, std::vector<int> numbers,
                                         FrameCoding coding, std::string part_type, std::string url) {
    auto next = std::make_shared<std::size_t>(0);
    return [source = std::move(source), numbers = std::move(numbers), coding, part_type = std::move(part_type),
            url = std::move(url), next] {
        std::string out;
        if (*next < numbers.size()) {
            const int n = numbers[(*next)++];
            const std::vector<std::uint8_t> bytes = frame_bytes(*source, n, coding);
            out.reserve(bytes.size() + 512);
            append_part(out, kBoundary, part_type, url + std::to_string(n),
                        std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
        } else if (*next == numbers.size()) {
            ++*next;
            close_multipart(out, kBoundary);
        }
        return out;
    };
}

}  // namespace

WadoRoutes::WadoRoutes(InstanceCatalog& catalog, FramesCache& frames, std::string prefix,
                       std::size_t max_frames_per_request)
    : catalog_(catalog), frames_(frames), prefix_(std::move(prefix)), max_frames_(max_frames_per_request) {}

HttpResponse WadoRoutes::instances(const HttpRequest& request) {
    const std::vector<StoredInstance> found = instances_named(catalog_, request);
    // A multipart body needs a part: a study or series whose instances are all gone is not there.
    if (found.empty()) throw Error(ErrorCode::NotFound, "no instances in " + request.path);
    const std::string accept = header(request, "accept");
    const Base base = base_of(request, prefix_);
    std::vector<InstancePart> parts;
    parts.reserve(found.size());
    for (const StoredInstance& i : found) {
        const InstanceMeta& m = i.meta;
        const auto ts = choose_instance_syntax(accept, m.transfer_syntax_uid, can_transcode);
        if (!ts) {
            std::string sendable = "transfer-syntax=* or " + m.transfer_syntax_uid;
            for (const char* other : {kExplicitLittle, kImplicitLittle})
                if (other != m.transfer_syntax_uid && can_transcode(m.transfer_syntax_uid, other))
                    sendable += std::string(", ") + other;
            return refused(HttpRefusal::NotAcceptable,
                           "instance " + m.sop_instance_uid + " is stored as " + m.transfer_syntax_uid +
                               "; accept multipart/related; type=\"application/dicom\" with " + sendable +
                               " (none named is " + kExplicitLittle + ")");
        }
        parts.push_back({i.path, m.transfer_syntax_uid, *ts,
                         base.instance(m.study_instance_uid, m.series_instance_uid, m.sop_instance_uid)});
    }
    HttpResponse r;
    r.content_type = std::string("multipart/related; type=\"") + kDicomMediaType + "\"; boundary=" + kBoundary;
    r.stream = instance_parts(std::move(parts));
    r.headers["Vary"] = "Accept";
    return r;
}

HttpResponse WadoRoutes::metadata(const HttpRequest& request) {
    const std::vector<StoredInstance> instances = instances_named(catalog_, request);
    std::string etag_source;
    for (const StoredInstance& i : instances) etag_source += i.sha256;
    const std::string etag =
        "\"" + (instances.size() == 1 ? instances[0].sha256 : std::to_string(std::hash<std::string>{}(etag_source))) +
        "-m\"";
    const bool single = request.params.count("instance") > 0;
    HttpResponse r;
    if (not_modified(request, etag)) {
        r.status = 304;
    } else {
        const Base base = base_of(request, prefix_);
        nlohmann::ordered_json body = nlohmann::ordered_json::array();
        for (std::size_t n = 0; n < instances.size(); ++n) {
            const InstanceMeta& m = instances[n].meta;
            const std::string uri =
                base.instance(m.study_instance_uid, m.series_instance_uid, m.sop_instance_uid) + "/bulkdata/7FE00010";
            body.push_back(dicom_json_of_file(instances[n].path, uri));
        }
        r = dicom_json(body);
    }
    r.headers["ETag"] = etag;
    // An instance never changes; a series or study may get more instances, so those revalidate.
    r.headers["Cache-Control"] = single ? kImmutable : "no-cache";
    return r;
}

HttpResponse WadoRoutes::pixel_data(const HttpRequest& request) {
    if (request.params.at("tag") != "7FE00010")
        throw Error(ErrorCode::NotFound, "no bulk data " + request.params.at("tag") + " (only Pixel Data, 7FE00010)");
    const std::vector<StoredInstance> found = instances_named(catalog_, request);
    const std::shared_ptr<InstanceFrames> source = frames_.get(found.front().path);
    std::vector<int> all(std::size_t(source->number_of_frames()));
    std::iota(all.begin(), all.end(), 1);
    return frames_answer(request, found.front(), source, all, "all");
}

HttpResponse WadoRoutes::frames(const HttpRequest& request) {
    const std::string& list = request.params.at("frames");
    const std::vector<int> numbers = frame_list(list);
    // A frame may be listed again and again: without a bound a short request asks for gigabytes.
    if (numbers.size() > max_frames_)
        return error(413, "too_many_frames",
                     "the request lists " + std::to_string(numbers.size()) + " frames; at most " +
                         std::to_string(max_frames_) + " per request (http.max_frames_per_request)");
    const std::vector<StoredInstance> found = instances_named(catalog_, request);
    return frames_answer(request, found.front(), frames_.get(found.front().path), numbers, list);
}

HttpResponse WadoRoutes::frames_answer(const HttpRequest& request, const StoredInstance& instance,
                                       const std::shared_ptr<InstanceFrames>& source, const std::vector<int>& numbers,
                                       const std::string& etag_frames) {
    for (const int n : numbers)
        if (n > source->number_of_frames())
            throw Error(ErrorCode::NotFound, "frame " + std::to_string(n) + " of an instance of " +
                                                 std::to_string(source->number_of_frames()) + " frames");
    const auto accept_it = request.headers.find("accept");
    const std::string accept = accept_it == request.headers.end() ? std::string() : accept_it->second;
    const auto choice =
        choose_frames(accept, source->transfer_syntax_uid(), source->encapsulated(), source->bits_allocated() == 8);
    if (!choice)
        return refused(
            HttpRefusal::NotAcceptable,
            "frames are stored as " + source->transfer_syntax_uid() +
                "; accept transfer-syntax=* or that syntax, application/octet-stream (" + kExplicitLittle + ")" +
                (source->bits_allocated() == 8
                     ? ", image/jpeg (" + std::string(kJpegBaseline) + ") or image/jp2 (" + kJ2kLossless + ")"
                     : std::string()));
    const std::string etag = "\"" + instance.sha256 + "-" + etag_frames + "-" + choice->transfer_syntax + "\"";
    const std::string part_type = choice->media_type + "; transfer-syntax=" + choice->transfer_syntax;
    HttpResponse r;
    if (not_modified(request, etag)) {
        r.status = 304;
    } else {
        const Base base = base_of(request, prefix_);
        const InstanceMeta& m = instance.meta;
        const std::string url =
            base.instance(m.study_instance_uid, m.series_instance_uid, m.sop_instance_uid) + "/frames/";
        r.stream = frame_parts(source, numbers, choice->coding, part_type, url);
    }
    r.content_type = "multipart/related; type=\"" + choice->media_type +
                     "\"; transfer-syntax=" + choice->transfer_syntax + "; boundary=" + kBoundary;
    r.headers["ETag"] = etag;
    r.headers["Cache-Control"] = kImmutable;
    r.headers["Vary"] = "Accept";
    return r;
}

}  // namespace scalestain::dicomweb
