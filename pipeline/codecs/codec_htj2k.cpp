#include "pipeline/codecs/codec_htj2k.hpp"

// ojph_arch.h first: it defines OJPH_EXPORT, which ojph_codestream.h and ojph_params.h use without including it.
#include <openjph/ojph_arch.h>
#include <openjph/ojph_codestream.h>
#include <openjph/ojph_file.h>
#include <openjph/ojph_mem.h>
#include <openjph/ojph_message.h>
#include <openjph/ojph_params.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr std::size_t kMaxDecodedPixels = std::size_t(1) << 28;  // as for JPEG 2000: refuses decompression bombs
constexpr int kWaveletLevels = 5;  // OpenJPH's default; 256x256 tiles keep an 8x8 lowest resolution

// OpenJPH reports an error by printing it to a process-wide FILE (stderr by default) and throwing
// std::runtime_error("ojph error"); warnings and information go to FILEs of their own. (0.9's configure_error
// and configure_warning do nothing, so its handlers cannot be replaced.) The error FILE is an unbuffered
// stream whose writes land in a string of the writing thread: the message of a failed call is then that
// thread's text, and a daemon's log gets it once, through the Error it becomes. Warnings and information
// are dropped.
thread_local std::string t_error_text;

ssize_t keep_error_text(void*, const char* bytes, std::size_t count) {
    try {
        if (t_error_text.size() < 1024) t_error_text.append(bytes, count);
    } catch (...) {
        // Losing the text of an error is better than unwinding through the C library.
    }
    return ssize_t(count);
}

ssize_t drop_text(void*, const char*, std::size_t count) { return ssize_t(count); }

FILE* open_text_sink(cookie_write_function_t* write) {
    FILE* file = fopencookie(nullptr, "w", cookie_io_functions_t{nullptr, write, nullptr, nullptr});
    // Unbuffered: each message reaches `write` within the fprintf of the thread that reports it.
    if (file != nullptr) std::setvbuf(file, nullptr, _IONBF, 0);
    return file;
}

// Installs the streams once, before the first codestream is made, and makes that first codestream: its
// constructor fills OpenJPH's tables of transform functions, guarded by plain bools (a data race if two
// threads made the first codestreams together). Clears this thread's error text.
void prepare_messages() {
    static const bool installed = [] {
        { const ojph::codestream first; }
        if (FILE* errors = open_text_sink(keep_error_text)) ojph::set_error_stream(errors);
        if (FILE* others = open_text_sink(drop_text)) {
            ojph::set_warning_stream(others);
            ojph::set_info_stream(others);
        }
        return true;
    }();
    (void)installed;
    t_error_text.clear();
}

// The text OpenJPH printed for the error `e` it threw on this thread.
std::string error_text(const std::runtime_error& e) {
    std::string text = t_error_text.empty() ? e.what() : t_error_text;
    while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
    return text;
}

bool starts_as_codestream(std::span<const std::uint8_t> b) {
    return b.size() >= 4 && b[0] == 0xFF && b[1] == 0x4F && b[2] == 0xFF && b[3] == 0x51;  // SOC, SIZ
}

// A complete codestream ends with EOC (DICOM may pad a frame to even length with one zero byte). OpenJPH
// decodes what a truncated one holds without complaint; this check makes truncation an error.
bool ends_as_codestream(std::span<const std::uint8_t> b) {
    std::size_t end = b.size();
    if (end > 0 && b[end - 1] == 0x00) --end;
    return end >= 2 && b[end - 2] == 0xFF && b[end - 1] == 0xD9;
}

// --- Decoding
// OpenJPH 0.9 asserts, and so aborts the process, where a main header's COD and QCD disagree: a 9/7
// wavelet without expounded quantisation, or fewer quantisation values than subbands. Such headers are
// refused here first. (Its block decoder has more such asserts, on damaged code-blocks, which no cheap
// check foresees: docs/conformance-statement.md, 8.3.)
std::string main_header_problem(std::span<const std::uint8_t> b) {
    int levels = -1, transform = -1, style = -1;
    std::size_t steps = 0;
    std::size_t at = 2;  // after SOC
    while (true) {
        if (at + 4 > b.size() || b[at] != 0xFF) return "the main header is cut short";
        const std::uint8_t marker = b[at + 1];
        if (marker == 0x90) break;  // SOT: the main header is over
        const std::size_t length = std::size_t(b[at + 2]) << 8 | b[at + 3];
        if (length < 2 || at + 2 + length > b.size()) return "a main header marker segment overruns the codestream";
        if (marker ==
            0x52) {  // COD: Lcod Scod, SGcod (progression, layers 2, MCT), SPcod (levels, xcb, ycb, style, wavelet)
            if (length < 12) return "COD segment too short";
            levels = b[at + 9];
            transform = b[at + 13];
        } else if (marker == 0x5C) {  // QCD: Lqcd Sqcd SPqcd...
            if (length < 4) return "QCD segment too short";
            style = b[at + 4] & 0x1F;
            steps = style == 0 ? length - 3 : (length - 3) / 2;
        }
        at += 2 + length;
    }
    if (levels < 0 || style < 0) return "no COD or no QCD segment in the main header";
    if (levels > 32) return "more than 32 decomposition levels";
    if (transform != 0 && transform != 1) return "unknown wavelet transform " + std::to_string(transform);
    if (transform == 1 ? style != 0 : style != 2)
        return "quantisation style " + std::to_string(style) + " does not fit the " + (transform ? "5/3" : "9/7") +
               " wavelet";
    if (steps < std::size_t(3 * levels + 1))
        return std::to_string(steps) + " quantisation values for " + std::to_string(3 * levels + 1) + " subbands";
    return {};
}

// The decoded samples of every component, row after row, as 8-bit values.
struct DecodedImage {
    int width = 0, height = 0, components = 0;
    std::vector<std::uint8_t> planes;  // components planes of width * height samples

    std::uint8_t* row(int component, int y) {
        return planes.data() + (std::size_t(component) * std::size_t(height) + std::size_t(y)) * std::size_t(width);
    }
};

[[noreturn]] void throw_corrupt(const std::string& what) { throw Error(ErrorCode::CorruptData, "HTJ2K: " + what); }

DecodedImage decode_image(std::span<const std::uint8_t> bytes) {
    prepare_messages();
    if (!starts_as_codestream(bytes)) throw_corrupt("not a JPEG 2000 codestream");
    if (!ends_as_codestream(bytes)) throw_corrupt("the codestream has no end (EOC) marker: truncated");
    if (const std::string problem = main_header_problem(bytes); !problem.empty()) throw_corrupt(problem);
    DecodedImage image;
    try {
        ojph::mem_infile file;
        file.open(bytes.data(), bytes.size());
        ojph::codestream codestream;
        codestream.read_headers(&file);
        ojph::param_siz siz = codestream.access_siz();
        const ojph::point extent = siz.get_image_extent(), offset = siz.get_image_offset();
        if (extent.x <= offset.x || extent.y <= offset.y) throw_corrupt("empty image");
        image.width = int(extent.x - offset.x);
        image.height = int(extent.y - offset.y);
        image.components = int(siz.get_num_components());
        if (image.components < 1) throw_corrupt("image without components");
        if (std::size_t(image.width) * std::size_t(image.height) > kMaxDecodedPixels)
            throw Error(ErrorCode::ResourceExhausted, "HTJ2K: image of " + std::to_string(image.width) + "x" +
                                                          std::to_string(image.height) +
                                                          " pixels exceeds the decode limit");
        // Only the first three components are used, but OpenJPH hands out every one.
        struct Component {
            int bit_depth;
            bool is_signed;
            int next_row = 0;
        };
        std::vector<Component> components;
        for (int c = 0; c < image.components; ++c) {
            const ojph::point sampling = siz.get_downsampling(ojph::ui32(c));
            if (sampling.x != 1 || sampling.y != 1)
                throw Error(ErrorCode::Unsupported, "HTJ2K: subsampled components are not supported");
            const int depth = int(siz.get_bit_depth(ojph::ui32(c)));
            if (depth < 1 || depth > 31) throw_corrupt("component precision " + std::to_string(depth));
            components.push_back({depth, siz.is_signed(ojph::ui32(c))});
        }
        const int kept = std::min(image.components, 3);
        image.planes.resize(std::size_t(kept) * std::size_t(image.width) * std::size_t(image.height));
        codestream.set_planar(false);
        codestream.create();
        const std::size_t lines = std::size_t(image.height) * std::size_t(image.components);
        for (std::size_t i = 0; i < lines; ++i) {
            ojph::ui32 c = 0;
            const ojph::line_buf* line = codestream.pull(c);
            if (line == nullptr || c >= components.size() || line->size < std::size_t(image.width))
                throw_corrupt("the decoder returned no line");
            Component& component = components[c];
            if (component.next_row >= image.height) throw_corrupt("the decoder returned too many lines");
            const int y = component.next_row++;
            if (int(c) >= kept) continue;
            const std::int64_t offset_value = component.is_signed ? std::int64_t(1) << (component.bit_depth - 1) : 0;
            const std::int64_t max = (std::int64_t(1) << component.bit_depth) - 1;
            std::uint8_t* out = image.row(int(c), y);
            const ojph::si32* in = line->i32;
            for (int x = 0; x < image.width; ++x) {
                const std::int64_t v = std::clamp<std::int64_t>(std::int64_t(in[x]) + offset_value, 0, max);
                out[x] = component.bit_depth == 8 ? std::uint8_t(v) : std::uint8_t((v * 255 + max / 2) / max);
            }
        }
        codestream.close();
    } catch (const Error&) {
        throw;
    } catch (const std::runtime_error& e) {  // OpenJPH's error
        throw_corrupt(error_text(e));
    } catch (const std::bad_alloc&) {
        throw Error(ErrorCode::ResourceExhausted, "HTJ2K: out of memory while decoding");
    } catch (const char* what) {  // OpenJPH 0.9 also throws bare strings on some damaged codestreams
        throw_corrupt(what != nullptr ? what : "the decoder failed");
    }
    return image;
}

// --- Encoding

int usable_levels(int width, int height) {
    // Each level halves the image; the lowest resolution keeps at least one pixel.
    const int side = std::min(width, height);
    int levels = 0;
    while (levels < kWaveletLevels && (side >> (levels + 1)) >= 1) ++levels;
    return levels;
}

template <typename Pixel>
std::vector<std::uint8_t> encode(ImageView<const Pixel> view, int precision) {
    prepare_messages();
    constexpr int kComponents = int(sizeof(Pixel));
    const int width = view.width(), height = view.height();
    try {
        ojph::codestream codestream;
        ojph::param_siz siz = codestream.access_siz();
        siz.set_image_extent(ojph::point(ojph::ui32(width), ojph::ui32(height)));
        siz.set_image_offset(ojph::point(0, 0));
        siz.set_tile_size(ojph::size(ojph::ui32(width), ojph::ui32(height)));  // one tile: the frame is a tile
        siz.set_tile_offset(ojph::point(0, 0));
        siz.set_num_components(ojph::ui32(kComponents));
        for (int c = 0; c < kComponents; ++c)
            siz.set_component(ojph::ui32(c), ojph::point(1, 1), ojph::ui32(precision), false);
        ojph::param_cod cod = codestream.access_cod();
        cod.set_num_decomposition(ojph::ui32(usable_levels(width, height)));
        cod.set_block_dims(64, 64);
        // RPCL (resolution first) lets a reader stop after the low resolutions; with one layer and one tile
        // the order costs nothing in size or speed.
        cod.set_progression_order("RPCL");
        cod.set_color_transform(kComponents == 3);
        cod.set_reversible(true);
        codestream.set_planar(false);  // lines interleaved by component: the colour transform needs it

        ojph::mem_outfile file;
        file.open(std::size_t(width) * std::size_t(height) * std::size_t(kComponents) / 2 + 1024);
        codestream.write_headers(&file);
        ojph::ui32 c = 0;
        ojph::line_buf* line = codestream.exchange(nullptr, c);
        for (int y = 0; y < height; ++y) {
            const auto* row = reinterpret_cast<const std::uint8_t*>(view.row(y));
            for (int i = 0; i < kComponents; ++i) {
                ojph::si32* out = line->i32;
                for (int x = 0; x < width; ++x) out[x] = row[x * kComponents + int(c)];
                line = codestream.exchange(line, c);
            }
        }
        codestream.flush();
        std::vector<std::uint8_t> bytes(file.get_data(), file.get_data() + file.tell());
        codestream.close();
        return bytes;
    } catch (const Error&) {
        throw;
    } catch (const std::runtime_error& e) {  // OpenJPH's error
        throw Error(ErrorCode::Internal, "HTJ2K: encoding failed: " + error_text(e));
    } catch (const std::bad_alloc&) {
        throw Error(ErrorCode::ResourceExhausted, "HTJ2K: out of memory while encoding");
    }
}

}  // namespace

bool is_htj2k_codestream(std::span<const std::uint8_t> bytes) noexcept {
    if (!starts_as_codestream(bytes)) return false;
    std::size_t at = 2;
    while (at + 4 <= bytes.size() && bytes[at] == 0xFF) {
        const std::uint8_t marker = bytes[at + 1];
        if (marker == 0x90) return false;  // SOT: the main header is over
        const std::size_t length = std::size_t(bytes[at + 2]) << 8 | bytes[at + 3];
        // CAP: Lcap(2) Pcap(4), whose bit 15 (counted from the most significant, 1-based) is Part 15.
        if (marker == 0x50) return length >= 6 && at + 8 <= bytes.size() && (bytes[at + 5] & 0x02) != 0;
        if (length < 2) return false;
        at += 2 + length;
    }
    return false;
}

RgbImage decode_htj2k_rgb(std::span<const std::uint8_t> bytes) {
    DecodedImage image = decode_image(bytes);
    RgbImage rgb(image.width, image.height);
    const bool colour = image.components >= 3;
    for (int y = 0; y < image.height; ++y) {
        const std::uint8_t* r = image.row(0, y);
        const std::uint8_t* g = image.row(colour ? 1 : 0, y);
        const std::uint8_t* b = image.row(colour ? 2 : 0, y);
        Rgb8* out = rgb.view().row(y);
        for (int x = 0; x < image.width; ++x) out[x] = Rgb8{r[x], g[x], b[x]};
    }
    return rgb;
}

GrayImage decode_htj2k_gray(std::span<const std::uint8_t> bytes) {
    DecodedImage image = decode_image(bytes);
    GrayImage gray(image.width, image.height);
    for (int y = 0; y < image.height; ++y) {
        std::uint8_t* out = gray.view().row(y);
        const std::uint8_t* r = image.row(0, y);
        if (image.components < 3) {
            std::copy(r, r + image.width, out);
            continue;
        }
        const std::uint8_t* g = image.row(1, y);
        const std::uint8_t* b = image.row(2, y);
        for (int x = 0; x < image.width; ++x) out[x] = luminance(r[x], g[x], b[x]);
    }
    return gray;
}

std::vector<std::uint8_t> encode_htj2k(ConstGrayView image, const Htj2kEncodeOptions& options) {
    if (image.empty()) throw Error(ErrorCode::InvalidArgument, "HTJ2K: cannot encode an empty image");
    if (options.precision < 8 || options.precision > 16)
        throw Error(ErrorCode::InvalidArgument,
                    "HTJ2K: precision " + std::to_string(options.precision) + " is outside 8..16");
    return encode<std::uint8_t>(image, options.precision);
}

std::vector<std::uint8_t> encode_htj2k(ConstRgbView image) {
    if (image.empty()) throw Error(ErrorCode::InvalidArgument, "HTJ2K: cannot encode an empty image");
    return encode<Rgb8>(image, 8);
}

}  // namespace scalestain
