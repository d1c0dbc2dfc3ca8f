#include "service/dicomweb/detail/rendered_routes.hpp"

#include <charconv>
#include <optional>

#include "dicom/read/image_layout.hpp"
#include "pipeline/base/error.hpp"
#include "service/dicomweb/detail/frame_cache.hpp"
#include "service/dicomweb/detail/frame_negotiation.hpp"
#include "service/dicomweb/detail/picture.hpp"
#include "service/dicomweb/detail/web_common.hpp"
#include "service/http/query_string.hpp"
#include "service/store/instance_catalog.hpp"

namespace scalestain::dicomweb {
namespace {

constexpr int kThumbnailSide = 256;
constexpr int kMaxViewportSide = 8192;

struct RenderParameters {
    std::optional<std::pair<int, int>> viewport;
    int quality = 90;
    std::string text;  // the parameters as given, for the ETag
};

int positive_number(const std::string& name, const std::string& text, int max) {
    int n = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), n);
    if (text.empty() || ec != std::errc{} || end != text.data() + text.size() || n < 1 || n > max)
        throw Error(ErrorCode::InvalidArgument,
                    name + " must be a number from 1 to " + std::to_string(max) + ", got '" + text + "'");
    return n;
}

RenderParameters render_parameters(const HttpRequest& request) {
    RenderParameters p;
    for (const auto& [name, value] : parse_query(request.query)) {
        if (name == "quality") {
            p.quality = positive_number("quality", value, 100);
        } else if (name == "viewport") {
            const auto comma = value.find(',');
            if (comma == std::string::npos || value.find(',', comma + 1) != std::string::npos)
                throw Error(ErrorCode::InvalidArgument,
                            "viewport must be 'width,height' (a source region is not supported), got '" + value + "'");
            p.viewport = std::pair{positive_number("viewport width", value.substr(0, comma), kMaxViewportSide),
                                   positive_number("viewport height", value.substr(comma + 1), kMaxViewportSide)};
        } else if (name == "accept" || name == "annotation" || name == "charset") {
            continue;  // annotation: nothing to burn in; accept and charset: the headers decide
        } else {
            throw Error(ErrorCode::InvalidArgument, "unknown parameter '" + name + "' of a rendered resource");
        }
        p.text += "&" + name + "=" + value;
    }
    return p;
}

// Frame `n` of the instance (MONOCHROME1 inverted; no palette yet).
Picture frame_of(InstanceFrames& frames, const ImageLayout& layout, int n) {
    return frame_picture(frames.decoded_frame(n), frames.columns(), frames.rows(), frames.samples_per_pixel(),
                         frames.bits_allocated(), layout.photometric_interpretation);
}

// The whole image of an instance: every tile of its first focal plane and optical path in place.
Picture whole_image(InstanceFrames& frames, const ImageLayout& layout) {
    Picture canvas = blank_picture(frames.samples_per_pixel() == 3, layout.grid.total_columns, layout.grid.total_rows);
    for (int row = 0; row < layout.grid.tiles_down(); ++row) {
        for (int col = 0; col < layout.grid.tiles_across(); ++col) {
            const int n =
                layout.tile_frames[std::size_t(row) * std::size_t(layout.grid.tiles_across()) + std::size_t(col)];
            if (n > 0)
                paste(frame_of(frames, layout, n), canvas, col * layout.grid.tile_columns, row * layout.grid.tile_rows);
        }
    }
    return canvas;
}

// What the file means to be seen: a monochrome map with a palette in its colours.
Picture shown(Picture picture, const ImageLayout& layout) {
    return layout.palette ? through_palette(std::move(picture), *layout.palette) : picture;
}

// The answer of a rendered resource: `render` is called only when the client lacks the picture.
template <typename Render>
HttpResponse answer(const HttpRequest& request, const std::string& etag_source, const std::string& cache_control,
                    std::optional<std::pair<int, int>> default_viewport, Render render) {
    const RenderParameters p = render_parameters(request);
    const auto type = choose_picture_type(header(request, "accept"));
    if (!type)
        return refused(HttpRefusal::NotAcceptable,
                       "rendered resources are image/jpeg or image/png, not '" + header(request, "accept") + "'");
    const std::string etag = "\"" + etag_source + p.text + "-" + media_type_of(*type) + "\"";
    HttpResponse r;
    if (not_modified(request, etag)) {
        r.status = 304;
    } else {
        Picture picture = render();
        if (const auto viewport = p.viewport ? p.viewport : default_viewport)
            picture = fit_into(picture, viewport->first, viewport->second);
        const std::vector<std::uint8_t> bytes = encode_picture(picture, *type, p.quality);
        r.body.assign(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    }
    r.content_type = media_type_of(*type);
    r.headers["ETag"] = etag;
    r.headers["Cache-Control"] = cache_control;
    r.headers["Vary"] = "Accept";
    return r;
}

std::uint64_t pixels_of(const ImageLayout& layout) {
    return std::uint64_t(layout.grid.total_columns) * std::uint64_t(layout.grid.total_rows);
}

}  // namespace

RenderedRoutes::RenderedRoutes(InstanceCatalog& catalog, FramesCache& frames, std::string prefix,
                               std::uint64_t max_pixels)
    : catalog_(catalog), frames_(frames), prefix_(std::move(prefix)), max_pixels_(max_pixels) {}

HttpResponse RenderedRoutes::frame(const HttpRequest& request) {
    const StoredInstance instance = instances_named(catalog_, request).front();
    const std::vector<int> numbers = frame_list(request.params.at("frames"));
    if (numbers.size() != 1)
        throw Error(ErrorCode::InvalidArgument,
                    "a rendered frame resource names one frame, not '" + request.params.at("frames") + "'");
    const std::shared_ptr<InstanceFrames> frames = frames_.get(instance.path);
    const int n = numbers.front();
    if (n > frames->number_of_frames())
        throw Error(ErrorCode::NotFound, "frame " + std::to_string(n) + " of an instance of " +
                                             std::to_string(frames->number_of_frames()) + " frames");
    return answer(request, instance.sha256 + "-" + std::to_string(n) + "-r", kImmutable, std::nullopt, [&] {
        const std::shared_ptr<const ImageLayout> layout = frames_.layout(instance.path);
        return shown(frame_of(*frames, *layout, n), *layout);
    });
}

HttpResponse RenderedRoutes::instance(const HttpRequest& request) {
    const StoredInstance instance = instances_named(catalog_, request).front();
    const std::shared_ptr<const ImageLayout> held = frames_.layout(instance.path);
    const ImageLayout& layout = *held;
    if (pixels_of(layout) > max_pixels_)
        throw Error(ErrorCode::InvalidArgument,
                    "the instance is " + std::to_string(layout.grid.total_columns) + " x " +
                        std::to_string(layout.grid.total_rows) + " pixels, more than the " +
                        std::to_string(max_pixels_) +
                        " rendered whole: ask for its frames (frames/{n}/rendered) or the series' thumbnail");
    return answer(request, instance.sha256 + "-r", kImmutable, std::nullopt,
                  [&] { return shown(whole_image(*frames_.get(instance.path), layout), layout); });
}

HttpResponse RenderedRoutes::thumbnail(const HttpRequest& request) {
    const std::vector<StoredInstance> named = instances_named(catalog_, request);
    // The instance itself when it fits; else (and for a series) the picture of the whole slide the
    // series holds, at the smallest size it is stored in.
    using Choice = std::pair<StoredInstance, std::shared_ptr<const ImageLayout>>;
    std::optional<Choice> chosen;
    if (request.params.count("instance")) {
        auto layout = frames_.layout(named.front().path);
        if (pixels_of(*layout) <= max_pixels_) chosen.emplace(named.front(), std::move(layout));
    }
    if (!chosen) {
        const std::vector<StoredInstance> series = catalog_.instances_of_series(named.front().meta.series_instance_uid);
        std::optional<Choice> thumbnail, smallest, overview;
        for (const StoredInstance& i : series) {
            std::shared_ptr<const ImageLayout> layout;
            try {
                layout = frames_.layout(i.path);
            } catch (const Error&) {
                continue;  // not an image this can render (another SOP class)
            }
            if (layout->flavor == ImageFlavor::Label) continue;  // labels are never shown
            auto& slot = layout->flavor == ImageFlavor::Thumbnail  ? thumbnail
                         : layout->flavor == ImageFlavor::Overview ? overview
                                                                   : smallest;
            if (pixels_of(*layout) > max_pixels_) continue;
            if (!slot || pixels_of(*layout) < pixels_of(*slot->second)) slot.emplace(i, std::move(layout));
        }
        chosen = thumbnail ? thumbnail : smallest ? smallest : overview;
        if (!chosen)
            throw Error(ErrorCode::InvalidArgument,
                        "the series has no thumbnail or overview image and no level of at most " +
                            std::to_string(max_pixels_) + " pixels to render");
    }
    const StoredInstance& instance = chosen->first;
    const ImageLayout& layout = *chosen->second;
    // A series may get more instances (a smaller level, a thumbnail): its thumbnail revalidates.
    const bool of_instance = request.params.count("instance") && instance.sha256 == named.front().sha256;
    return answer(request, instance.sha256 + "-t", of_instance ? kImmutable : "no-cache",
                  std::pair{kThumbnailSide, kThumbnailSide},
                  [&] { return shown(whole_image(*frames_.get(instance.path), layout), layout); });
}

}  // namespace scalestain::dicomweb
