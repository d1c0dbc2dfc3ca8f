// The decode-only limit of a conversion: decodes, once, every frame `scalestain convert` decodes (every
// tile of every start level of the sensitivity plan), with the same reader (dicom/read/frame_source.hpp:
// the same libjpeg-turbo / OpenJPEG calls and flags) on the same number of threads, and nothing else.
// tests/bench/convert_bench.sh divides the conversion's time by this one.
// With --deconvolve, each decoded frame is also deconvolved into the importance map as the conversion
// does (H-DAB's DAB channel, the default range and gate floor): the floor of any Scale Stain conversion,
// which must decode and deconvolve every start-level pixel, before gating, subsampling and encoding.
//
// Usage: decode_only [--threads N] [--deconvolve] SLIDE_FOLDER_OR_FILES...   (N = 0: one per core)
// Prints: "decode-only: F frames, P Mpixel in S s (R Mpixel/s) on N threads" ("decode+deconvolve: ...").
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "dicom/read/frame_source.hpp"
#include "service/convert/slide_converter.hpp"
#include "dicom/read/wsi_series_reader.hpp"
#include "pipeline/deconvolver.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/importance_gate.hpp"
#include "pipeline/stain_presets.hpp"
#include "pipeline/base/thread_pool.hpp"

using namespace scalestain;

int main(int argc, char** argv) {
    unsigned threads = 0;
    bool deconvolve = false;
    std::vector<std::string> paths;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        if (arg == "--threads" && i + 1 < argc) threads = unsigned(std::atoi(argv[++i]));
        else if (arg == "--deconvolve") deconvolve = true;
        else paths.push_back(arg);
    }
    if (paths.empty()) {
        std::fprintf(stderr, "usage: decode_only [--threads N] [--deconvolve] SLIDE_FOLDER_OR_FILES...\n");
        return 64;
    }
    try {
        const Deconvolver deconvolver(stain_matrix_from_spec("H-DAB"), "dab",
                                      gated_range(ImportanceGate{}, ImportanceRange{}));
        const WsiSeries series = read_single_series(paths);
        const std::vector<int> start_levels = start_source_levels(series);

        ThreadPool pool(threads);
        std::vector<FrameSource> sources(pool.size());
        std::atomic<unsigned> next_source{0};
        std::atomic<std::uint64_t> frames{0}, pixels{0};
        const auto t0 = std::chrono::steady_clock::now();
        for (const int start : start_levels) {
            const WsiLevel& level = series.levels[std::size_t(start)];
            const int across = level.grid.tiles_across();
            const int down = level.grid.tiles_down();
            // One chunk of tiles per pool thread, each with its own FrameSource and tile buffer.
            next_source = 0;
            pool.parallel_for(pool.size(), [&](std::size_t chunk) {
                FrameSource& source = sources[next_source++];
                RgbImage tile(level.grid.tile_columns, level.grid.tile_rows);
                GrayImage map(level.grid.tile_columns, level.grid.tile_rows);
                for (std::size_t t = chunk; t < std::size_t(across) * std::size_t(down); t += pool.size()) {
                    if (source.read_tile(level, int(t % std::size_t(across)), int(t / std::size_t(across)),
                                         tile.view()) == TileStatus::Decoded)
                        ++frames;
                    if (deconvolve) deconvolver.run(tile.view(), map.view());
                }
            });
            pixels += std::uint64_t(level.grid.total_columns) * std::uint64_t(level.grid.total_rows);
        }
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("%s: %llu frames, %.1f Mpixel in %.3f s (%.1f Mpixel/s) on %u threads\n",
                    deconvolve ? "decode+deconvolve" : "decode-only", static_cast<unsigned long long>(frames.load()),
                    double(pixels.load()) / 1e6, seconds, double(pixels.load()) / 1e6 / seconds, pool.size());
        return 0;
    } catch (const Error& e) {
        std::fprintf(stderr, "decode_only: %s\n", e.what());
        return 1;
    }
}
