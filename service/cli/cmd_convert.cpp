// `scalestain convert`: DICOM WSI files or folders in, Scale Stain derived series out, offline.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "dicom/write/frame_encoder.hpp"
#include "dicom/read/wsi_series_reader.hpp"
#include "pipeline/base/error.hpp"
#include "service/cli/commands.hpp"
#include "service/cli/stain_options.hpp"
#include "service/convert/slide_converter.hpp"

namespace scalestain::cli {
namespace {

constexpr const char* kUsage = "scalestain convert --stain NAME --channel NAME --out DIR [OPTIONS] PATH...";

// A one-line progress bar, redrawn in place, only when stderr is a terminal.
class ProgressBar {
public:
    ProgressBar() : enabled_(::isatty(STDERR_FILENO) == 1) {}
    void show(const std::string& series, const ConversionProgress& p) {
        if (!enabled_ || p.strips_total == 0) return;
        const int width = 30;
        const int filled = int(width * p.strips_done / p.strips_total);
        std::fprintf(stderr, "\r%-20.20s pyramid %d/%d [%.*s%*s] %3d%%", series.c_str(), p.pyramid + 1, p.pyramids,
                     filled, "##############################", width - filled, "",
                     int(100 * p.strips_done / p.strips_total));
        std::fflush(stderr);
        dirty_ = true;
    }
    void clear() {
        if (dirty_) std::fprintf(stderr, "\r%*s\r", 72, "");
        dirty_ = false;
    }

private:
    bool enabled_;
    bool dirty_ = false;
};

std::string human_bytes(std::uint64_t b) {
    char buf[32];
    if (b >= (1ull << 30)) std::snprintf(buf, sizeof buf, "%.2f GiB", double(b) / double(1ull << 30));
    else if (b >= (1ull << 20)) std::snprintf(buf, sizeof buf, "%.1f MiB", double(b) / double(1ull << 20));
    else std::snprintf(buf, sizeof buf, "%.1f KiB", double(b) / 1024.0);
    return buf;
}

// --content-datetime, checked before any input is read so that a typo fails at once, not per series.
std::string content_datetime_from(const CommandLine& cl) {
    const std::string value = cl.value_or("content-datetime", "");
    if (!value.empty() && (value.size() != 14 || value.find_first_not_of("0123456789") != std::string::npos))
        throw Error(ErrorCode::InvalidArgument,
                    "--content-datetime must be 14 digits YYYYMMDDHHMMSS, not '" + value + "'");
    return value;
}

// A sensitivity label as convert prints it: a magnification ("10x", "2.5x") or a start level ("level 2").
bool is_sensitivity_label(const std::string& label) {
    const auto digits = [](const std::string& s, std::size_t from, std::size_t to, bool fraction) {
        if (from >= to) return false;
        bool point = false;
        for (std::size_t i = from; i < to; ++i) {
            if (fraction && s[i] == '.' && !point && i > from && i + 1 < to) point = true;
            else if (s[i] < '0' || s[i] > '9') return false;
        }
        return true;
    };
    if (label.rfind("level ", 0) == 0) return digits(label, 6, label.size(), false);
    return label.size() > 1 && label.back() == 'x' && digits(label, 0, label.size() - 1, true);
}

// --preview SENSITIVITY[,BLEND]: the label as convert prints it ("10x", "level 2"; a start level may always be
// named "level N"), then the blending factor (default PreviewOptions::blend). Whether the series yields the
// label is checked once the inputs are read, before anything is written.
std::optional<PreviewOptions> preview_from(const CommandLine& cl) {
    const auto value = cl.value("preview");
    if (!value) return std::nullopt;
    const auto bad = [&](const std::string& why) {
        return Error(
            ErrorCode::InvalidArgument,
            "--preview expects SENSITIVITY[,BLEND] such as 10x, 10x,0.75 or 'level 2,0.75': '" + *value + "' " + why);
    };
    PreviewOptions preview;
    const std::size_t comma = value->rfind(',');
    const std::string label_part = value->substr(0, comma);
    const std::size_t first = label_part.find_first_not_of(' ');
    const std::size_t last = label_part.find_last_not_of(' ');
    if (first == std::string::npos) throw bad("names no sensitivity");
    preview.sensitivity_label = label_part.substr(first, last - first + 1);
    if (!is_sensitivity_label(preview.sensitivity_label))
        throw bad("names no sensitivity: give a magnification such as 10x or a start level such as 'level 0'");
    if (comma != std::string::npos) {
        const std::string blend = value->substr(comma + 1);
        char* end = nullptr;
        preview.blend = std::strtod(blend.c_str(), &end);
        if (blend.empty() || end != blend.c_str() + blend.size() || !(preview.blend >= 0.0 && preview.blend <= 1.0))
            throw bad("has a blending factor outside [0, 1]");
    }
    preview.jpeg_quality = int(cl.integer_or("preview-quality", preview.jpeg_quality, 1, 100));
    return preview;
}

}  // namespace

int run_convert(const Args& args) {
    OptionSpec spec;
    add_stain_options(spec);
    spec.with_value.insert({"out", "codec", "threads", "jpeg-quality", "optical-path", "focal-plane",
                            "content-datetime", "preview", "preview-quality", "carrier"});
    spec.flags.insert({"quiet", "keep-start-level", "palette"});
    const CommandLine cl(args, spec);
    if (cl.help()) {
        std::printf(
            "usage: %s\n\n"
            "Reads VL Whole Slide Microscopy instances (files, or folders searched recursively), groups them\n"
            "into series, and writes for every sensitivity (every source level larger than one tile) a derived\n"
            "series: the importance map of the chosen stain channel at that level and its max-subsampled\n"
            "levels, as DICOM under DIR/<source series UID>/sensitivity-<magnification>/.\n\n"
            "options:\n%s"
            "  --out DIR              output folder (created if needed)\n"
            "  --codec NAME           derived frames: j2k (JPEG 2000 lossless, the default: decoded by every\n"
            "                         WSI viewer), rle (lossless, fastest, but Orthanc's WSI viewer and Slim\n"
            "                         cannot show it), jpegls (lossless, smallest), htj2k (High-Throughput\n"
            "                         JPEG 2000 lossless, several times faster than j2k; newer viewers only),\n"
            "                         uncompressed, or jpeg (lossy, see --jpeg-quality)\n"
            "  --jpeg-quality Q       1..100, for --codec jpeg (default %d)\n"
            "  --threads N            worker threads (default: one per core)\n"
            "  --optical-path ID      optical path to process when a level has several (default: the first)\n"
            "  --focal-plane N        focal plane to process, 0-based (default 0)\n"
            "  --preview S[,BLEND]    also write a blended RGB JPEG series of sensitivity S, a label as printed\n"
            "                         (10x, 2.5x) or a start level ('level 0'): the map in the stain's colour\n"
            "                         over the original, blending factor BLEND (0..1, default %g) at the\n"
            "                         overview, fading to the original at the start level, in\n"
            "                         DIR/<series UID>/preview-<S>/; a label the input lacks is refused\n"
            "                         before anything is written\n"
            "  --preview-quality Q    JPEG quality of the preview, 1..100 (default %d)\n"
            "  --keep-start-level     also write each pyramid's start level, the full-resolution map (four\n"
            "                         times the pixels, about three times the bytes; by default it is left\n"
            "                         out, as viewers never blend it: the blending has faded out there)\n"
            "  --palette              give the maps' optical path a palette from black to the stain's colour,\n"
            "                         for viewers that colour a monochrome path by it (dicom-microscopy-viewer\n"
            "                         over scalestaind); off by default, since over Orthanc's DICOMweb that\n"
            "                         viewer refuses a series with one\n"
            "  --carrier parametric-map\n"
            "                         also write each sensitivity as a Parametric Map in the source's Frame\n"
            "                         of Reference (stored values 0..255 linear in the stain's optical density,\n"
            "                         od_background to od_full), for viewers that overlay it on the slide with\n"
            "                         an opacity (Slim, dicom-microscopy-viewer), in\n"
            "                         DIR/<series UID>/parametric-map-<S>/; JPEG 2000, or HTJ2K or\n"
            "                         uncompressed with --codec htj2k or uncompressed\n"
            "  --quiet                no progress bar and no per-series lines, only the summary\n"
            "  --content-datetime T   Content Date/Time of the derived instances, YYYYMMDDHHMMSS (default:\n"
            "                         now); fixed, the same input gives byte-identical files\n",
            kUsage, stain_options_help().c_str(), kDefaultJpegQuality, PreviewOptions{}.blend,
            PreviewOptions{}.jpeg_quality);
        return 0;
    }
    if (cl.positionals().empty())
        throw Error(ErrorCode::InvalidArgument, std::string("no input given (usage: ") + kUsage + ")");

    ConversionParams params;
    params.stain = cl.required("stain");
    params.channel = cl.required("channel");
    const StainMapping check = stain_mapping_from(cl);  // validates stain, channel, range and gate before any work
    params.range = check.range;
    params.gate = check.gate;
    params.estimate_vectors = check.estimate_vectors;
    params.estimate_floor = check.estimate_floor;
    if (const auto codec = cl.value("codec")) params.codec = frame_codec_from_string(*codec);
    params.jpeg_quality = int(cl.integer_or("jpeg-quality", params.jpeg_quality, 1, 100));
    params.omit_start_level = !cl.flag("keep-start-level");
    params.palette = cl.flag("palette");
    if (const auto carrier = cl.value("carrier")) {
        if (*carrier != "parametric-map")
            throw Error(ErrorCode::InvalidArgument, "--carrier takes parametric-map, not '" + *carrier + "'");
        params.parametric_map = true;
    }
    ConversionOptions options;
    options.threads = unsigned(cl.integer_or("threads", 0, 0, 256));
    options.content_datetime = content_datetime_from(cl);
    options.preview = preview_from(cl);
    const std::filesystem::path out_root = cl.required("out");
    const bool quiet = cl.flag("quiet");

    ScanOptions scan;
    scan.optical_path = cl.value_or("optical-path", "");
    scan.focal_plane = int(cl.integer_or("focal-plane", 0, 0, 10000));
    const ScanResult found = scan_paths(cl.positionals(), scan);
    // One unusable input and nothing else: its problem is the error, on one line that names the file.
    if (found.series.empty() && found.problems.size() == 1)
        throw Error(found.problems.front().code, found.problems.front().message);
    for (const ScanProblem& p : found.problems) std::fprintf(stderr, "skipped %s\n", p.message.c_str());
    if (found.series.empty()) {
        if (!found.problems.empty())
            throw Error(found.problems.front().code, "no usable VL Whole Slide Microscopy series found (" +
                                                         std::to_string(found.problems.size()) + " files skipped)");
        throw Error(ErrorCode::NotFound, "no VL Whole Slide Microscopy instance found");
    }

    // A preview no series can give is a usage error, found before any folder is made.
    if (options.preview)
        for (const WsiSeries& series : found.series) try {
                check_preview(series, *options.preview);
            } catch (const Error& e) {
                if (e.code() == ErrorCode::InvalidArgument) throw;  // others are the series' own failure, below
            }

    ProgressBar bar;
    ConversionResult total;
    std::uint64_t levels = 0;
    int failed = 0;
    for (const WsiSeries& series : found.series) {
        const std::filesystem::path dir = out_root / series.series_instance_uid;
        std::error_code ec;
        std::filesystem::create_directories(dir, ec);
        if (ec) throw Error(ErrorCode::Io, "cannot create " + dir.string() + ": " + ec.message());
        options.output_directory = dir.string();
        options.on_progress = [&](const ConversionProgress& p) {
            if (!quiet) bar.show(series.series_instance_uid, p);
        };
        options.on_note = [&](const std::string& note) {
            bar.clear();
            std::fprintf(stderr, "note: %s\n", note.c_str());
        };
        try {
            const ConversionResult r = convert_series(series, params, options);
            bar.clear();
            for (const ConvertedPyramid& p : r.pyramids) {
                std::uint64_t n = 0;
                for (const WrittenInstance& w : p.instances) n = std::max<std::uint64_t>(n, std::uint64_t(w.level) + 1);
                levels += n;
                if (!quiet)
                    std::printf("%s: sensitivity %s (source level %d): %llu levels, series %s\n",
                                series.series_instance_uid.c_str(), p.sensitivity_label.c_str(), p.start_level,
                                static_cast<unsigned long long>(n), p.series_instance_uid.c_str());
                if (!quiet && p.parametric_map)
                    std::printf("%s: parametric map of sensitivity %s: %zu instances, series %s\n",
                                series.series_instance_uid.c_str(), p.sensitivity_label.c_str(),
                                p.parametric_map->instances.size(), p.parametric_map->series_instance_uid.c_str());
                if (!quiet && p.preview)
                    std::printf("%s: preview of sensitivity %s (blend %g): %zu levels, series %s\n",
                                series.series_instance_uid.c_str(), p.sensitivity_label.c_str(), options.preview->blend,
                                p.preview->instances.size(), p.preview->series_instance_uid.c_str());
            }
            total.pyramids.insert(total.pyramids.end(), r.pyramids.begin(), r.pyramids.end());
            total.tiles_written += r.tiles_written;
            total.bytes_written += r.bytes_written;
            total.source_bytes += r.source_bytes;
            total.base_pixels += r.base_pixels;
            total.broken_frames += r.broken_frames;
            total.seconds += r.seconds;
        } catch (const Error& e) {
            bar.clear();
            ++failed;
            if (found.series.size() == 1) throw;  // the error line says it all: one series was given
            std::fprintf(stderr, "series %s: %s\n", series.series_instance_uid.c_str(), e.what());
        }
    }
    const double mps = total.seconds > 0 ? double(total.base_pixels) / 1e6 / total.seconds : 0.0;
    const double overhead = total.source_bytes ? 100.0 * double(total.bytes_written) / double(total.source_bytes) : 0.0;
    std::printf(
        "converted %zu series: %zu pyramids, %llu levels, %llu tiles, %.1f base-level Mpixel/s, %s written "
        "(%llu bytes, previews and parametric maps included, %.1f%% of the source's %s), %d broken frames, %.1f s -> "
        "%s\n",
        found.series.size() - std::size_t(failed), total.pyramids.size(), static_cast<unsigned long long>(levels),
        static_cast<unsigned long long>(total.tiles_written), mps, human_bytes(total.bytes_written).c_str(),
        static_cast<unsigned long long>(total.bytes_written), overhead, human_bytes(total.source_bytes).c_str(),
        total.broken_frames, total.seconds, out_root.c_str());
    return failed ? 1 : 0;
}

}  // namespace scalestain::cli
