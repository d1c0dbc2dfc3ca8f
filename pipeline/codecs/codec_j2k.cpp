#include "pipeline/codecs/codec_j2k.hpp"

#include <openjpeg.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr std::size_t kMaxDecodedPixels = std::size_t(1) << 28;  // as for PNG: refuses decompression bombs
constexpr std::uint8_t kJp2Signature[] = {0x00, 0x00, 0x00, 0x0C, 'j', 'P', ' ', ' ', 0x0D, 0x0A, 0x87, 0x0A};
constexpr std::uint8_t kCodestreamStart[] = {0xFF, 0x4F, 0xFF, 0x51};  // SOC, then SIZ

struct CodecDeleter {
    void operator()(opj_codec_t* codec) const { opj_destroy_codec(codec); }
};
struct StreamDeleter {
    void operator()(opj_stream_t* stream) const { opj_stream_destroy(stream); }
};
struct ImageDeleter {
    void operator()(opj_image_t* image) const { opj_image_destroy(image); }
};
using CodecPtr = std::unique_ptr<opj_codec_t, CodecDeleter>;
using StreamPtr = std::unique_ptr<opj_stream_t, StreamDeleter>;
using ImagePtr = std::unique_ptr<opj_image_t, ImageDeleter>;

// OpenJPEG reports errors through a callback and then returns false; the text is kept for the Error.
void collect_message(const char* message, void* client_data) {
    auto* messages = static_cast<std::string*>(client_data);
    try {
        if (!messages->empty()) messages->append("; ");
        messages->append(message);
        while (!messages->empty() && (messages->back() == '\n' || messages->back() == ' ')) messages->pop_back();
    } catch (...) {
        // Losing the text of an error is better than unwinding through C.
    }
}

void ignore_message(const char*, void*) {}

void install_handlers(opj_codec_t* codec, std::string& errors) {
    opj_set_error_handler(codec, collect_message, &errors);
    opj_set_warning_handler(codec, ignore_message, nullptr);
    opj_set_info_handler(codec, ignore_message, nullptr);
}

// --- Memory streams

struct MemoryReader {
    const std::uint8_t* data;
    std::size_t size;
    std::size_t position = 0;
};

OPJ_SIZE_T read_memory(void* buffer, OPJ_SIZE_T count, void* user) {
    auto* in = static_cast<MemoryReader*>(user);
    if (in->position >= in->size) return OPJ_SIZE_T(-1);  // end of stream, as OpenJPEG expects it
    const std::size_t n = std::min<std::size_t>(count, in->size - in->position);
    std::memcpy(buffer, in->data + in->position, n);
    in->position += n;
    return n;
}

OPJ_OFF_T skip_memory(OPJ_OFF_T count, void* user) {
    auto* in = static_cast<MemoryReader*>(user);
    if (count < 0) {
        if (std::size_t(-count) > in->position) return -1;
        in->position -= std::size_t(-count);
        return count;
    }
    const std::size_t n = std::min<std::size_t>(std::size_t(count), in->size - in->position);
    in->position += n;
    return OPJ_OFF_T(n);
}

OPJ_BOOL seek_memory(OPJ_OFF_T position, void* user) {
    auto* in = static_cast<MemoryReader*>(user);
    if (position < 0 || std::size_t(position) > in->size) return OPJ_FALSE;
    in->position = std::size_t(position);
    return OPJ_TRUE;
}

struct MemoryWriter {
    std::vector<std::uint8_t> bytes;
    std::size_t position = 0;
    bool out_of_memory = false;

    bool reserve_to(std::size_t end) {
        try {
            if (bytes.size() < end) bytes.resize(end);
            return true;
        } catch (const std::bad_alloc&) {
            out_of_memory = true;
            return false;
        }
    }
};

OPJ_SIZE_T write_memory(void* buffer, OPJ_SIZE_T count, void* user) {
    auto* out = static_cast<MemoryWriter*>(user);
    if (!out->reserve_to(out->position + count)) return OPJ_SIZE_T(-1);
    std::memcpy(out->bytes.data() + out->position, buffer, count);
    out->position += count;
    return count;
}

OPJ_OFF_T skip_writer(OPJ_OFF_T count, void* user) {
    auto* out = static_cast<MemoryWriter*>(user);
    if (count < 0 && std::size_t(-count) > out->position) return -1;
    const std::size_t target = std::size_t(OPJ_OFF_T(out->position) + count);
    if (!out->reserve_to(target)) return -1;
    out->position = target;
    return count;
}

OPJ_BOOL seek_writer(OPJ_OFF_T position, void* user) {
    auto* out = static_cast<MemoryWriter*>(user);
    if (position < 0 || !out->reserve_to(std::size_t(position))) return OPJ_FALSE;
    out->position = std::size_t(position);
    return OPJ_TRUE;
}

// --- Decoding

[[noreturn]] void throw_corrupt(const char* what, const std::string& errors) {
    throw Error(ErrorCode::CorruptData,
                std::string("JPEG 2000: ") + what + (errors.empty() ? std::string() : ": " + errors));
}

ImagePtr decode_image(std::span<const std::uint8_t> bytes) {
    const J2kContainer container = detect_j2k_container(bytes);
    if (container == J2kContainer::None) {
        throw Error(ErrorCode::CorruptData, "JPEG 2000: neither a JP2 file nor a J2K codestream");
    }
    std::string errors;
    CodecPtr codec(opj_create_decompress(container == J2kContainer::Jp2 ? OPJ_CODEC_JP2 : OPJ_CODEC_J2K));
    if (!codec) throw Error(ErrorCode::ResourceExhausted, "JPEG 2000: cannot create a decoder");
    install_handlers(codec.get(), errors);
    opj_dparameters_t parameters;
    opj_set_default_decoder_parameters(&parameters);
    if (!opj_setup_decoder(codec.get(), &parameters)) throw_corrupt("cannot set up the decoder", errors);
    // Strict mode refuses truncated codestreams instead of decoding what is there.
    opj_decoder_set_strict_mode(codec.get(), OPJ_TRUE);

    MemoryReader reader{bytes.data(), bytes.size()};
    const OPJ_SIZE_T chunk = OPJ_SIZE_T(std::clamp<std::size_t>(bytes.size(), 4096, OPJ_J2K_STREAM_CHUNK_SIZE));
    StreamPtr stream(opj_stream_create(chunk, OPJ_TRUE));
    if (!stream) throw Error(ErrorCode::ResourceExhausted, "JPEG 2000: cannot create a stream");
    opj_stream_set_user_data(stream.get(), &reader, nullptr);
    opj_stream_set_user_data_length(stream.get(), bytes.size());
    opj_stream_set_read_function(stream.get(), read_memory);
    opj_stream_set_skip_function(stream.get(), skip_memory);
    opj_stream_set_seek_function(stream.get(), seek_memory);

    opj_image_t* raw = nullptr;
    const bool header_read = opj_read_header(stream.get(), codec.get(), &raw);
    ImagePtr image(raw);
    if (!header_read || !image) throw_corrupt("cannot read the header", errors);
    const std::size_t pixels = std::size_t(image->x1 - image->x0) * std::size_t(image->y1 - image->y0);
    if (pixels > kMaxDecodedPixels) {
        throw Error(ErrorCode::ResourceExhausted, "JPEG 2000: image of " + std::to_string(image->x1 - image->x0) + "x" +
                                                      std::to_string(image->y1 - image->y0) +
                                                      " pixels exceeds the decode limit");
    }
    if (!opj_decode(codec.get(), stream.get(), image.get()) || !opj_end_decompress(codec.get(), stream.get())) {
        throw_corrupt("cannot decode", errors);
    }
    return image;
}

// Reads one component at image pixel positions, whatever its subsampling and precision.
class ComponentSampler {
public:
    ComponentSampler(const opj_image_t& image, const opj_image_comp_t& component) : component_(component) {
        if (component.data == nullptr || component.w == 0 || component.h == 0 || component.dx == 0 ||
            component.dy == 0 || component.prec == 0 || component.prec > 31) {
            throw Error(ErrorCode::CorruptData, "JPEG 2000: a component has no usable samples");
        }
        image_x0_ = image.x0;
        image_y0_ = image.y0;
        offset_ = component.sgnd ? (std::int64_t(1) << (component.prec - 1)) : 0;
        max_ = (std::int64_t(1) << component.prec) - 1;
    }

    // Column index of the sample covering image column x (0-based in the image area).
    std::size_t column(std::uint32_t x) const {
        return index(image_x0_ + x, component_.dx, component_.x0, component_.w);
    }
    std::size_t line(std::uint32_t y) const { return index(image_y0_ + y, component_.dy, component_.y0, component_.h); }

    std::uint8_t at(std::size_t column, std::size_t line) const {
        const std::int64_t v =
            std::clamp<std::int64_t>(component_.data[line * component_.w + column] + offset_, 0, max_);
        if (component_.prec == 8) return std::uint8_t(v);
        return std::uint8_t((v * 255 + max_ / 2) / max_);
    }

private:
    static std::size_t index(std::uint32_t reference, std::uint32_t step, std::uint32_t first, std::uint32_t count) {
        const std::int64_t i = std::int64_t(reference / step) - std::int64_t(first);
        return std::size_t(std::clamp<std::int64_t>(i, 0, std::int64_t(count) - 1));
    }

    const opj_image_comp_t& component_;
    std::uint32_t image_x0_ = 0;
    std::uint32_t image_y0_ = 0;
    std::int64_t offset_ = 0;
    std::int64_t max_ = 255;
};

std::uint8_t clamp_to_byte(double v) { return std::uint8_t(std::clamp(std::lround(v), 0L, 255L)); }

// Full-range YCbCr (sYCC) to RGB, as JFIF defines it.
Rgb8 sycc_to_rgb(std::uint8_t y, std::uint8_t cb, std::uint8_t cr) {
    const double u = cb - 128.0, v = cr - 128.0;
    return {clamp_to_byte(y + 1.402 * v), clamp_to_byte(y - 0.344136 * u - 0.714136 * v), clamp_to_byte(y + 1.772 * u)};
}

RgbImage to_rgb(const opj_image_t& image) {
    if (image.numcomps == 0 || image.comps == nullptr) {
        throw Error(ErrorCode::Unsupported, "JPEG 2000: image without components");
    }
    const int width = int(image.x1 - image.x0), height = int(image.y1 - image.y0);
    RgbImage rgb(width, height);
    const bool colour = image.numcomps >= 3;
    const bool sycc = colour && image.color_space == OPJ_CLRSPC_SYCC;
    const ComponentSampler c0(image, image.comps[0]);
    const ComponentSampler c1(image, image.comps[colour ? 1 : 0]);
    const ComponentSampler c2(image, image.comps[colour ? 2 : 0]);
    for (int y = 0; y < height; ++y) {
        const std::size_t l0 = c0.line(std::uint32_t(y)), l1 = c1.line(std::uint32_t(y)),
                          l2 = c2.line(std::uint32_t(y));
        Rgb8* row = rgb.view().row(y);
        for (int x = 0; x < width; ++x) {
            const std::uint8_t a = c0.at(c0.column(std::uint32_t(x)), l0);
            const std::uint8_t b = c1.at(c1.column(std::uint32_t(x)), l1);
            const std::uint8_t c = c2.at(c2.column(std::uint32_t(x)), l2);
            row[x] = sycc ? sycc_to_rgb(a, b, c) : Rgb8{a, b, c};
        }
    }
    return rgb;
}

// --- Encoding

// Resolutions when the options leave them to the encoder (before usable_resolutions reduces them for small
// images). Lossless: 4 (3 wavelet levels); on 256x256 and 255x130 importance tiles 3 to 6 resolutions coded
// within a few percent of each other in speed (T1 coding dominates), 4 was as fast as any and each level
// fewer saved 1-2 % of the bytes, while 1-2 resolutions code the DC-shifted background (-128) of a sparse
// map at full size and are slower. Lossy: 6, as before (the coarser levels matter to the rate control).
constexpr int kLosslessAutoResolutions = 4;
constexpr int kLossyAutoResolutions = 6;

int usable_resolutions(int requested, int width, int height) {
    // Each wavelet level halves the image; OpenJPEG refuses levels that would leave less than one pixel.
    int resolutions = 1;
    while (resolutions < requested && (std::min(width, height) >> resolutions) >= 1) ++resolutions;
    return resolutions;
}

int chosen_resolutions(const J2kEncodeOptions& options, int width, int height) {
    if (options.resolutions != kJ2kAutoResolutions) return usable_resolutions(options.resolutions, width, height);
    return usable_resolutions(options.lossless ? kLosslessAutoResolutions : kLossyAutoResolutions, width, height);
}

void check_options(const J2kEncodeOptions& options) {
    if (!options.lossless && !(options.compression_ratio > 1.0)) {
        throw Error(ErrorCode::InvalidArgument,
                    "JPEG 2000: compression ratio " + std::to_string(options.compression_ratio) + " must exceed 1");
    }
    if (options.resolutions != kJ2kAutoResolutions && (options.resolutions < 1 || options.resolutions > 32)) {
        throw Error(ErrorCode::InvalidArgument,
                    "JPEG 2000: " + std::to_string(options.resolutions) + " resolutions is outside 1..32");
    }
    if (options.precision < 8 || options.precision > 16)
        throw Error(ErrorCode::InvalidArgument,
                    "JPEG 2000: precision " + std::to_string(options.precision) + " is outside 8..16");
}

// The encoder parameters every call starts from (opj_set_default_encoder_parameters clears ~20 KB).
const opj_cparameters_t& default_parameters() {
    static const opj_cparameters_t parameters = [] {
        opj_cparameters_t p;
        opj_set_default_encoder_parameters(&p);
        p.tcp_numlayers = 1;  // one quality layer
        p.cp_disto_alloc = 1;
        p.cblockw_init = p.cblockh_init = 64;  // the largest code-blocks: fewest of them, best coding
        p.mode = 0;                  // no code-block mode switches: BYPASS was 10-40 % faster on dense tiles but
                                     // coded sparse ones 50 % larger and all-zero ones 4x larger
        p.tile_size_on = OPJ_FALSE;  // one tile: the frame is already a tile
        p.csty = 0;                  // no SOP / EPH markers, default precincts
        return p;
    }();
    return parameters;
}

// OpenJPEG always writes a COM marker segment ("Created by OpenJPEG version ...") in the main header; it is
// informative only (ISO 15444-1 A.9.2) and nothing points across it (no TLM, PLM or PPM are written), so it
// is dropped: 39 bytes, over a quarter of an all-zero tile's codestream.
void drop_comments(std::vector<std::uint8_t>& bytes) {
    std::size_t at = 2;  // after SOC
    while (at + 4 <= bytes.size() && bytes[at] == 0xFF) {
        const std::uint8_t marker = bytes[at + 1];
        if (marker == 0x90) return;  // SOT: the main header is over
        const std::size_t length = (std::size_t(bytes[at + 2]) << 8) | bytes[at + 3];
        if (length < 2 || at + 2 + length > bytes.size()) return;
        if (marker == 0x64) {
            bytes.erase(bytes.begin() + std::ptrdiff_t(at), bytes.begin() + std::ptrdiff_t(at + 2 + length));
        } else {
            at += 2 + length;
        }
    }
}

template <typename Pixel>
std::vector<std::uint8_t> encode(ImageView<const Pixel> view, const J2kEncodeOptions& options) {
    constexpr int kComponents = int(sizeof(Pixel));
    const int width = view.width(), height = view.height();
    const std::size_t pixels = view.pixel_count();

    opj_image_cmptparm_t component_parameters[kComponents];
    std::memset(component_parameters, 0, sizeof component_parameters);
    for (auto& p : component_parameters) {
        p.dx = p.dy = 1;
        p.w = OPJ_UINT32(width);
        p.h = OPJ_UINT32(height);
        p.prec = OPJ_UINT32(kComponents == 1 ? options.precision : 8);
        p.sgnd = 0;
    }
    // opj_image_tile_create leaves the samples unallocated: opj_image_create would clear them, only for them
    // to be overwritten here.
    ImagePtr image(opj_image_tile_create(OPJ_UINT32(kComponents), component_parameters,
                                         kComponents == 3 ? OPJ_CLRSPC_SRGB : OPJ_CLRSPC_GRAY));
    if (!image) throw Error(ErrorCode::ResourceExhausted, "JPEG 2000: cannot allocate the image");
    for (int c = 0; c < kComponents; ++c) {
        image->comps[c].data = static_cast<OPJ_INT32*>(opj_image_data_alloc(pixels * sizeof(OPJ_INT32)));
        if (!image->comps[c].data) throw Error(ErrorCode::ResourceExhausted, "JPEG 2000: cannot allocate the image");
    }
    image->x0 = image->y0 = 0;
    image->x1 = OPJ_UINT32(width);
    image->y1 = OPJ_UINT32(height);
    for (int y = 0; y < height; ++y) {
        const auto* row = reinterpret_cast<const std::uint8_t*>(view.row(y));
        if constexpr (kComponents == 1) {
            OPJ_INT32* out = image->comps[0].data + std::size_t(y) * std::size_t(width);
            for (int x = 0; x < width; ++x) out[x] = row[x];
        } else {
            for (int c = 0; c < kComponents; ++c) {
                OPJ_INT32* out = image->comps[c].data + std::size_t(y) * std::size_t(width);
                for (int x = 0; x < width; ++x) out[x] = row[x * kComponents + c];
            }
        }
    }

    opj_cparameters_t parameters = default_parameters();
    parameters.tcp_rates[0] = options.lossless ? 0.0f : float(options.compression_ratio);
    parameters.irreversible = options.lossless ? 0 : 1;
    parameters.tcp_mct = kComponents == 3 ? 1 : 0;
    parameters.numresolution = chosen_resolutions(options, width, height);
    if (options.bypass) parameters.mode = 1;  // BYPASS, the code-block style's bit 0

    std::string errors;
    CodecPtr codec(opj_create_compress(OPJ_CODEC_J2K));
    if (!codec) throw Error(ErrorCode::ResourceExhausted, "JPEG 2000: cannot create an encoder");
    install_handlers(codec.get(), errors);
    MemoryWriter writer;
    // The stream's buffer is the output buffer: sized for the raw samples (lossless codestreams of 8-bit
    // samples hardly exceed them), the codestream usually reaches write_memory in one piece, at the end.
    const std::size_t chunk =
        std::clamp<std::size_t>(pixels * std::size_t(kComponents) + 4096, 4096, OPJ_J2K_STREAM_CHUNK_SIZE);
    StreamPtr stream(opj_stream_create(OPJ_SIZE_T(chunk), OPJ_FALSE));
    if (!stream) throw Error(ErrorCode::ResourceExhausted, "JPEG 2000: cannot create a stream");
    opj_stream_set_user_data(stream.get(), &writer, nullptr);
    opj_stream_set_write_function(stream.get(), write_memory);
    opj_stream_set_skip_function(stream.get(), skip_writer);
    opj_stream_set_seek_function(stream.get(), seek_writer);

    const bool ok = opj_setup_encoder(codec.get(), &parameters, image.get()) &&
                    opj_start_compress(codec.get(), image.get(), stream.get()) &&
                    opj_encode(codec.get(), stream.get()) && opj_end_compress(codec.get(), stream.get());
    if (writer.out_of_memory) throw Error(ErrorCode::ResourceExhausted, "JPEG 2000: out of memory while encoding");
    if (!ok) throw Error(ErrorCode::Internal, "JPEG 2000: encoding failed: " + errors);
    drop_comments(writer.bytes);
    return std::move(writer.bytes);
}

// --- Constant gray tiles: one codestream per (width, height, value, resolutions), made once.

bool constant_gray(ConstGrayView view, std::uint8_t& value) {
    const std::uint8_t* first = view.row(0);
    value = first[0];
    const auto width = std::size_t(view.width());
    if (view.stride() == view.width()) {
        // Contiguous: all pixels equal their successor. memcmp stops at the first difference.
        return std::memcmp(first, first + 1, view.pixel_count() - 1) == 0;
    }
    if (width > 1 && std::memcmp(first, first + 1, width - 1) != 0) return false;
    for (int y = 1; y < view.height(); ++y) {
        if (std::memcmp(view.row(y), first, width) != 0) return false;
    }
    return true;
}

// Everything the codestream of a constant tile depends on: a key without `bypass` would hand out whichever
// variant was cached first, and the output would depend on thread timing.
struct ConstantKey {
    int width, height, resolutions, precision;
    bool bypass;
    std::uint8_t value;
    friend bool operator<(const ConstantKey& a, const ConstantKey& b) {
        return std::tie(a.width, a.height, a.resolutions, a.precision, a.bypass, a.value) <
               std::tie(b.width, b.height, b.resolutions, b.precision, b.bypass, b.value);
    }
};

// A pyramid meets few constant tiles: mostly 0 (and 255 where stain saturates) at the tile size and at the
// sizes of its right and bottom edges. Past the bound the cache starts afresh.
constexpr std::size_t kMaxCachedConstants = 256;

class ConstantCache {
public:
    std::vector<std::uint8_t> get(ConstGrayView view, std::uint8_t value, const J2kEncodeOptions& options) {
        const ConstantKey key{view.width(),      view.height(),  options.resolutions,
                              options.precision, options.bypass, value};
        {
            const std::lock_guard lock(mutex_);
            if (const auto it = entries_.find(key); it != entries_.end()) return it->second;
        }
        std::vector<std::uint8_t> bytes = encode<std::uint8_t>(view, options);  // outside the lock
        const std::lock_guard lock(mutex_);
        if (entries_.size() >= kMaxCachedConstants) entries_.clear();
        // A racing thread may have stored the same bytes first (encoding is deterministic); either will do.
        entries_.emplace(key, bytes);
        return bytes;
    }

private:
    std::mutex mutex_;
    std::map<ConstantKey, std::vector<std::uint8_t>> entries_;
};

ConstantCache& constant_cache() {
    static ConstantCache cache;
    return cache;
}

}  // namespace

J2kContainer detect_j2k_container(std::span<const std::uint8_t> bytes) noexcept {
    auto starts_with = [&](std::span<const std::uint8_t> magic) {
        return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin());
    };
    if (starts_with(kJp2Signature)) return J2kContainer::Jp2;
    if (starts_with(kCodestreamStart)) return J2kContainer::Codestream;
    return J2kContainer::None;
}

RgbImage decode_j2k_rgb(std::span<const std::uint8_t> bytes) { return to_rgb(*decode_image(bytes)); }

GrayImage decode_j2k_gray(std::span<const std::uint8_t> bytes) {
    const ImagePtr image = decode_image(bytes);
    if (image->numcomps >= 3) {
        const RgbImage rgb = to_rgb(*image);
        GrayImage gray(rgb.width(), rgb.height());
        for (int y = 0; y < rgb.height(); ++y)
            for (int x = 0; x < rgb.width(); ++x) {
                const Rgb8 p = rgb.at(x, y);
                gray.at(x, y) = luminance(p.r, p.g, p.b);
            }
        return gray;
    }
    if (image->numcomps == 0 || image->comps == nullptr) {
        throw Error(ErrorCode::Unsupported, "JPEG 2000: image without components");
    }
    const int width = int(image->x1 - image->x0), height = int(image->y1 - image->y0);
    GrayImage gray(width, height);
    const ComponentSampler sampler(*image, image->comps[0]);
    for (int y = 0; y < height; ++y) {
        const std::size_t line = sampler.line(std::uint32_t(y));
        for (int x = 0; x < width; ++x) gray.at(x, y) = sampler.at(sampler.column(std::uint32_t(x)), line);
    }
    return gray;
}

std::vector<std::uint8_t> encode_j2k(ConstGrayView image, const J2kEncodeOptions& options) {
    if (image.empty()) throw Error(ErrorCode::InvalidArgument, "JPEG 2000: cannot encode an empty image");
    check_options(options);
    std::uint8_t value = 0;
    if (options.lossless && constant_gray(image, value)) return constant_cache().get(image, value, options);
    return encode<std::uint8_t>(image, options);
}

std::vector<std::uint8_t> encode_j2k(ConstRgbView image, const J2kEncodeOptions& options) {
    if (image.empty()) throw Error(ErrorCode::InvalidArgument, "JPEG 2000: cannot encode an empty image");
    check_options(options);
    if (options.precision != 8) throw Error(ErrorCode::InvalidArgument, "JPEG 2000: RGB is coded at 8 bits only");
    return encode<Rgb8>(image, options);
}

}  // namespace scalestain
