// Tile codec throughput, in pixels per second: JPEG decode/encode of a 256x256 RGB tile at quality 90, PNG
// encode of a 256x256 importance tile, JPEG 2000 lossless encode/decode of a 256x256 gray tile and of
// importance-map tiles: "sparse" (0 but for a few bright disks: a sparse stain), "dense" (the H-DAB DAB map
// of the tile, stain almost everywhere), "zero" (all 0, the most common tile of a sparse map), "edge" (the
// sparse tile cut to 255x130, as at the right and bottom edges of a level).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/codecs/codec_jpeg.hpp"
#include "pipeline/codecs/codec_png.hpp"
#include "pipeline/deconvolver.hpp"
#include "pipeline/stain_presets.hpp"

namespace scalestain {
namespace {

constexpr int kTile = 256;

// The real IHC image when the shared data sits beside the project (or SCALESTAIN_SHARED_DATA names it);
// otherwise a synthetic texture, which codes faster than tissue does.
RgbImage load_tile() {
    std::filesystem::path shared = std::filesystem::path(__FILE__).parent_path() / "../../../shared/data/real";
    if (const char* env = std::getenv("SCALESTAIN_SHARED_DATA")) shared = env;
    std::ifstream in(shared / "ihc" / "skimage_ihc.png", std::ios::binary);
    RgbImage tile(kTile, kTile);
    if (in) {
        const std::vector<std::uint8_t> png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        const RgbImage image = decode_png_rgb(png);
        if (image.width() >= 2 * kTile && image.height() >= 2 * kTile) {
            copy_pixels(image.view().sub(kTile / 2, kTile / 2, kTile, kTile), tile.view());
            return tile;
        }
    }
    for (int y = 0; y < kTile; ++y)
        for (int x = 0; x < kTile; ++x) {
            const double t = std::sin(x * 0.21) * std::cos(y * 0.17) + std::sin((x + y) * 0.05);
            tile.at(x, y) = {std::uint8_t(180 + 40 * t), std::uint8_t(140 + 50 * t), std::uint8_t(170 - 30 * t)};
        }
    return tile;
}

const RgbImage& tile() {
    static const RgbImage t = load_tile();
    return t;
}

GrayImage luminance(const RgbImage& rgb) {
    GrayImage gray(rgb.width(), rgb.height());
    for (int y = 0; y < rgb.height(); ++y)
        for (int x = 0; x < rgb.width(); ++x) {
            const Rgb8 p = rgb.at(x, y);
            gray.at(x, y) = scalestain::luminance(p.r, p.g, p.b);
        }
    return gray;
}

// An importance tile as a coarser level looks: stain density (here the optical density of the red channel,
// which brown DAB absorbs), 4x4 max-subsampled and shown at tile size.
GrayImage importance_tile() {
    const RgbImage& rgb = tile();
    GrayImage map(kTile, kTile);
    for (int by = 0; by < kTile; by += 4)
        for (int bx = 0; bx < kTile; bx += 4) {
            double od = 0;
            for (int y = by; y < by + 4; ++y)
                for (int x = bx; x < bx + 4; ++x) od = std::max(od, -std::log10((rgb.at(x, y).r + 1) / 256.0));
            const auto v = std::uint8_t(std::clamp(od * 255.0 / 1.0, 0.0, 255.0));
            for (int y = by; y < by + 4; ++y)
                for (int x = bx; x < bx + 4; ++x) map.at(x, y) = v;
        }
    return map;
}

GrayImage sparse_map_tile() {
    GrayImage map(kTile, kTile);
    const int disks[][3] = {{40, 60, 9}, {180, 30, 5}, {120, 200, 14}, {230, 150, 3}};
    for (const auto& d : disks)
        for (int y = d[1] - d[2]; y <= d[1] + d[2]; ++y)
            for (int x = d[0] - d[2]; x <= d[0] + d[2]; ++x)
                if ((x - d[0]) * (x - d[0]) + (y - d[1]) * (y - d[1]) <= d[2] * d[2])
                    map.at(x, y) = std::uint8_t(160 + (x * 7 + y * 3) % 90);
    return map;
}

GrayImage dense_map_tile() { return Deconvolver(preset_stain_matrix("H-DAB"), "DAB").run(tile().view()); }

enum class MapTile { Sparse, Dense, Zero, Edge };

GrayImage map_tile(MapTile kind) {
    switch (kind) {
        case MapTile::Sparse:
            return sparse_map_tile();
        case MapTile::Dense:
            return dense_map_tile();
        case MapTile::Zero:
            return GrayImage(kTile, kTile);
        case MapTile::Edge: {
            const GrayImage sparse = sparse_map_tile();
            GrayImage edge(255, 130);
            copy_pixels(sparse.view().sub(0, 0, 255, 130), edge.view());
            return edge;
        }
    }
    return {};
}

void set_pixels(benchmark::State& state, std::size_t bytes, std::size_t pixels = std::size_t(kTile) * kTile) {
    state.SetItemsProcessed(std::int64_t(state.iterations()) * std::int64_t(pixels));
    state.counters["bytes"] = double(bytes);
}

void BM_JpegDecodeRgb(benchmark::State& state) {
    const auto chroma = state.range(0) == 444 ? JpegChroma::S444 : JpegChroma::S420;
    const std::vector<std::uint8_t> jpeg = encode_jpeg(tile().view(), {90, chroma});
    JpegDecoder decoder;
    RgbImage out(kTile, kTile);
    for (auto _ : state) {
        decoder.decode_into(jpeg, out.view());
        benchmark::DoNotOptimize(out.data());
    }
    set_pixels(state, jpeg.size());
}
BENCHMARK(BM_JpegDecodeRgb)->Arg(420)->Arg(444);

void BM_JpegEncodeRgb(benchmark::State& state) {
    const auto chroma = state.range(0) == 444 ? JpegChroma::S444 : JpegChroma::S420;
    JpegEncoder encoder;
    std::size_t size = 0;
    for (auto _ : state) {
        const auto jpeg = encoder.encode(tile().view(), {90, chroma});
        size = jpeg.size();
        benchmark::DoNotOptimize(jpeg.data());
    }
    set_pixels(state, size);
}
BENCHMARK(BM_JpegEncodeRgb)->Arg(420)->Arg(444);

void BM_PngEncodeImportance(benchmark::State& state) {
    const GrayImage map = importance_tile();
    std::size_t size = 0;
    for (auto _ : state) {
        const auto png = encode_png(map.view(), int(state.range(0)));
        size = png.size();
        benchmark::DoNotOptimize(png.data());
    }
    set_pixels(state, size);
}
BENCHMARK(BM_PngEncodeImportance)->Arg(1)->Arg(kPngDefaultCompressionLevel)->Arg(6);

void BM_J2kLosslessEncodeGray(benchmark::State& state) {
    const GrayImage gray = luminance(tile());
    std::size_t size = 0;
    for (auto _ : state) {
        const auto j2k = encode_j2k(gray.view());
        size = j2k.size();
        benchmark::DoNotOptimize(j2k.data());
    }
    set_pixels(state, size);
}
BENCHMARK(BM_J2kLosslessEncodeGray);

void BM_J2kLosslessDecodeGray(benchmark::State& state) {
    const std::vector<std::uint8_t> j2k = encode_j2k(luminance(tile()).view());
    for (auto _ : state) {
        const GrayImage gray = decode_j2k_gray(j2k);
        benchmark::DoNotOptimize(gray.data());
    }
    set_pixels(state, j2k.size());
}
BENCHMARK(BM_J2kLosslessDecodeGray);

// encode_j2k as the frame encoders call it (lossless, default options) on importance-map tiles.
void BM_J2kLosslessEncodeMap(benchmark::State& state, MapTile kind) {
    const GrayImage map = map_tile(kind);
    J2kEncodeOptions options;
    options.lossless = true;
    std::size_t size = 0;
    for (auto _ : state) {
        const auto j2k = encode_j2k(map.view(), options);
        size = j2k.size();
        benchmark::DoNotOptimize(j2k.data());
    }
    std::size_t zeros = 0;
    for (int y = 0; y < map.height(); ++y)
        for (int x = 0; x < map.width(); ++x) zeros += map.at(x, y) == 0;
    set_pixels(state, size, map.view().pixel_count());
    state.counters["zero_fraction"] = double(zeros) / double(map.view().pixel_count());
}
BENCHMARK_CAPTURE(BM_J2kLosslessEncodeMap, sparse, MapTile::Sparse);
BENCHMARK_CAPTURE(BM_J2kLosslessEncodeMap, dense, MapTile::Dense);
BENCHMARK_CAPTURE(BM_J2kLosslessEncodeMap, zero, MapTile::Zero);
BENCHMARK_CAPTURE(BM_J2kLosslessEncodeMap, edge, MapTile::Edge);

void BM_J2kLosslessDecodeMap(benchmark::State& state, MapTile kind) {
    const GrayImage map = map_tile(kind);
    const std::vector<std::uint8_t> j2k = encode_j2k(map.view());
    for (auto _ : state) {
        const GrayImage gray = decode_j2k_gray(j2k);
        benchmark::DoNotOptimize(gray.data());
    }
    set_pixels(state, j2k.size(), map.view().pixel_count());
}
BENCHMARK_CAPTURE(BM_J2kLosslessDecodeMap, sparse, MapTile::Sparse);
BENCHMARK_CAPTURE(BM_J2kLosslessDecodeMap, dense, MapTile::Dense);
BENCHMARK_CAPTURE(BM_J2kLosslessDecodeMap, zero, MapTile::Zero);

}  // namespace
}  // namespace scalestain
