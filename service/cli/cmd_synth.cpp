// `scalestain synth`: a synthetic H-DAB slide with exact ground truth, written as a scanner would deliver
// it (a DICOM VL WSI series with its pyramid), optionally also as a tiled JPEG TIFF.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "dicom/write/frame_encoder.hpp"
#include "pipeline/base/error.hpp"
#include "service/cli/command_line.hpp"
#include "service/cli/commands.hpp"
#include "service/synth/synthetic_series.hpp"

namespace scalestain::cli {
namespace {

constexpr const char* kUsage = "scalestain synth --out DIR --width W --height H [OPTIONS]";

constexpr const char* kHelp =
    "usage: scalestain synth --out DIR --width W --height H [OPTIONS]\n\n"
    "Writes a synthetic immunohistochemistry slide (hematoxylin counterstain, DAB objects) to DIR, which is\n"
    "created if needed: a DICOM VL Whole Slide Microscopy series (RGB, 0.25 um/pixel at the base, one\n"
    "instance per level, each level the 2x2 mean of the one above down to the first that fits one tile),\n"
    "DIR/ground_truth.json (every DAB object: id, x, y, radius, minor_radius, angle, peak_concentration in\n"
    "base level pixels) and, with --tiff, DIR/slide.tif. The same options give the same pixels and UIDs.\n\n"
    "options:\n"
    "  --out DIR        output folder\n"
    "  --width W        base level width in pixels (1..16777216)\n"
    "  --height H       base level height in pixels (1..16777216)\n"
    "  --tile N         square tile size, even, 16..4096 (default 256)\n"
    "  --seed N         slide seed (default 1)\n"
    "  --density D      expected DAB objects per megapixel of tissue, 0..5000 (default 30)\n"
    "  --dab-strength MIN,MAX\n"
    "                   peak concentration (OD) of the DAB objects, uniform in [MIN, MAX], 0 < MIN <= MAX\n"
    "                   <= 3 (default 0.1,1.2); e.g. 0.12,0.2 for a population of weakly stained cells\n"
    "  --dab-radius MIN,MAX\n"
    "                   semi-major axis of the DAB objects in pixels, uniform in [MIN, MAX], 1 <= MIN <=\n"
    "                   MAX <= 64 (default 3,15)\n"
    "  --stain-od R,G,B OD vector of the objects' stain (default DAB's 0.268,0.570,0.776), to draw another\n"
    "                   preset's target stain\n"
    "  --counterstain-od R,G,B\n"
    "                   OD vector of the counterstain (default hematoxylin's 0.650,0.704,0.286)\n"
    "  --sparse         TILED_SPARSE: leave out tiles that are entirely glass (default TILED_FULL)\n"
    "  --codec NAME     jpeg (baseline, 4:2:0, YBR_FULL_422), j2k or htj2k (lossless) or uncompressed\n"
    "                   (default jpeg)\n"
    "  --quality Q      JPEG quality 1..100 (default 90)\n"
    "  --levels N       number of levels, base included (default: down to one tile)\n"
    "  --tiff           also write DIR/slide.tif, the pyramid as a tiled JPEG TIFF (BigTIFF over 4 GiB)\n"
    "  --texture IMAGE  tile a real tissue image (PNG/JPEG/TIFF) over the slide, mirrored at its edges, instead\n"
    "                   of the synthetic tissue: real-scan texture for benchmarks (no DAB objects: --density 0)\n"
    "  --threads N      worker threads, 0 = all cores (default 0)\n";

FrameCodec codec_named(const std::string& name) {
    if (name == "jpeg") return FrameCodec::JpegBaseline;
    if (name == "j2k") return FrameCodec::Jpeg2000Lossless;
    if (name == "htj2k") return FrameCodec::Htj2kLossless;
    if (name == "uncompressed") return FrameCodec::Uncompressed;
    throw Error(ErrorCode::InvalidArgument, "--codec must be jpeg, j2k, htj2k or uncompressed, got '" + name + "'");
}

// "a,b,c" as `count` numbers; Throws Error(InvalidArgument) naming the option otherwise.
std::vector<double> numbers(const std::string& option, const std::string& text, std::size_t count) {
    std::vector<double> out;
    std::size_t at = 0;
    while (at <= text.size()) {
        const std::size_t comma = std::min(text.find(',', at), text.size());
        const std::string item = text.substr(at, comma - at);
        char* end = nullptr;
        const double v = std::strtod(item.c_str(), &end);
        if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(v)) break;
        out.push_back(v);
        at = comma + 1;
    }
    if (out.size() != count || at != text.size() + 1)
        throw Error(ErrorCode::InvalidArgument,
                    "--" + option + " needs " + std::to_string(count) + " comma-separated numbers, got '" + text + "'");
    return out;
}

OdVector od_vector(const std::string& option, const std::string& text) {
    const std::vector<double> v = numbers(option, text, 3);
    return {float(v[0]), float(v[1]), float(v[2])};
}

}  // namespace

int run_synth(const Args& args) {
    OptionSpec spec;
    spec.with_value = {"out",     "width",        "height",     "tile",     "seed",
                       "density", "codec",        "quality",    "levels",   "threads",
                       "texture", "dab-strength", "dab-radius", "stain-od", "counterstain-od"};
    spec.flags = {"sparse", "tiff"};
    const CommandLine cl(args, spec);
    if (cl.help()) {
        std::printf("%s", kHelp);
        return 0;
    }
    cl.expect_positionals(0, kUsage);

    SyntheticSeriesOptions options;
    options.output_directory = cl.required("out");
    if (!cl.value("width") || !cl.value("height"))
        throw Error(ErrorCode::InvalidArgument,
                    std::string("missing --") + (cl.value("width") ? "height" : "width") + " (usage: " + kUsage + ")");
    options.slide.width = int(cl.integer_or("width", 0, 1, 1 << 24));
    options.slide.height = int(cl.integer_or("height", 0, 1, 1 << 24));
    options.slide.seed = std::uint64_t(cl.integer_or("seed", 1, 0, (1LL << 62)));
    options.texture_path = cl.value_or("texture", "");
    options.slide.dab_objects_per_megapixel =
        cl.real_or("density", options.texture_path.empty() ? 30.0 : 0.0, 0.0, 5000.0);
    if (const auto strength = cl.value("dab-strength")) {
        const std::vector<double> range = numbers("dab-strength", *strength, 2);
        options.slide.dab_min_strength = float(range[0]);
        options.slide.dab_max_strength = float(range[1]);
    }
    if (const auto radius = cl.value("dab-radius")) {
        const std::vector<double> range = numbers("dab-radius", *radius, 2);
        options.slide.dab_min_radius = float(range[0]);
        options.slide.dab_max_radius = float(range[1]);
    }
    if (const auto od = cl.value("stain-od")) options.slide.dab_od = od_vector("stain-od", *od);
    if (const auto od = cl.value("counterstain-od")) options.slide.hematoxylin_od = od_vector("counterstain-od", *od);
    options.tile = int(cl.integer_or("tile", 256, 16, 4096));
    options.codec = codec_named(cl.value_or("codec", "jpeg"));
    options.jpeg_quality = int(cl.integer_or("quality", 90, 1, 100));
    options.levels = int(cl.integer_or("levels", 0, 1, 32));
    options.sparse = cl.flag("sparse");
    options.tiff = cl.flag("tiff");
    options.software_version = SCALESTAIN_VERSION;
    ThreadPool pool(unsigned(cl.integer_or("threads", 0, 0, 256)));

    const auto start = std::chrono::steady_clock::now();
    const SyntheticSeriesResult result = write_synthetic_series(options, pool);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    for (const SourceInstance& instance : result.instances)
        std::printf("%s level %d, %d frames\n", instance.path.c_str(), instance.level, instance.frames);
    std::printf("%s %llu DAB objects\n", result.ground_truth_path.c_str(),
                static_cast<unsigned long long>(result.dab_objects));
    if (!result.tiff_path.empty()) std::printf("%s\n", result.tiff_path.c_str());
    const double megapixels = double(options.slide.width) * double(options.slide.height) / 1e6;
    std::printf("%llu tiles written, %llu glass tiles left out; %.1f Mpixel in %.2f s (%.1f Mpixel/s)\n",
                static_cast<unsigned long long>(result.tiles_written),
                static_cast<unsigned long long>(result.tiles_omitted), megapixels, seconds,
                seconds > 0 ? megapixels / seconds : 0.0);
    return 0;
}

}  // namespace scalestain::cli
