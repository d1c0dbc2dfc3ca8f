// Lossless codecs of 256x256 importance tiles, in pixels per second, one core, with the encoded size
// ("bytes", mean over the tiles): DICOM RLE encode and decode, native pixel data (a copy), JPEG 2000 and
// HTJ2K lossless encode. Tiles: "real", the four 256x256 tiles of the H-DAB DAB map of tests/data/skimage_ihc.png
// (scikit-image's IHC image); "sparse", a map that is 0 but for a few bright disks (a sparse stain at a
// fine level); "noise", uniform random bytes (the worst case for run lengths).
#include <benchmark/benchmark.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <stdexcept>
#include <vector>

#include "pipeline/codecs/codec_htj2k.hpp"
#include "pipeline/codecs/codec_j2k.hpp"
#include "pipeline/codecs/codec_png.hpp"
#include "pipeline/codecs/codec_rle.hpp"
#include "pipeline/deconvolver.hpp"
#include "pipeline/stain_presets.hpp"

namespace scalestain {
namespace {

constexpr int kTile = 256;

enum class Map { Real, Sparse, Noise };

std::vector<GrayImage> real_tiles() {
    const auto path = std::filesystem::path(__FILE__).parent_path() / "../data/skimage_ihc.png";
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("missing " + path.string());
    const std::vector<std::uint8_t> png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const RgbImage rgb = decode_png_rgb(png);
    const GrayImage map = Deconvolver(preset_stain_matrix("H-DAB"), "DAB").run(rgb.view());
    std::vector<GrayImage> tiles;
    for (int y = 0; y + kTile <= map.height(); y += kTile)
        for (int x = 0; x + kTile <= map.width(); x += kTile) {
            GrayImage tile(kTile, kTile);
            copy_pixels(map.view().sub(x, y, kTile, kTile), tile.view());
            tiles.push_back(std::move(tile));
        }
    return tiles;
}

GrayImage sparse_tile() {
    GrayImage tile(kTile, kTile);
    const int disks[][3] = {{40, 60, 9}, {180, 30, 5}, {120, 200, 14}, {230, 150, 3}};
    for (const auto& d : disks)
        for (int y = d[1] - d[2]; y <= d[1] + d[2]; ++y)
            for (int x = d[0] - d[2]; x <= d[0] + d[2]; ++x)
                if ((x - d[0]) * (x - d[0]) + (y - d[1]) * (y - d[1]) <= d[2] * d[2])
                    tile.at(x, y) = std::uint8_t(160 + (x * 7 + y * 3) % 90);
    return tile;
}

GrayImage noise_tile() {
    std::mt19937 rng(7);
    GrayImage tile(kTile, kTile);
    for (int y = 0; y < kTile; ++y)
        for (int x = 0; x < kTile; ++x) tile.at(x, y) = std::uint8_t(rng());
    return tile;
}

const std::vector<GrayImage>& tiles(Map map) {
    static const std::vector<GrayImage> real = real_tiles();
    static const std::vector<GrayImage> sparse = {sparse_tile()};
    static const std::vector<GrayImage> noise = {noise_tile()};
    return map == Map::Real ? real : map == Map::Sparse ? sparse : noise;
}

// Runs `encode` over the map's tiles in turn and reports pixels per second and the mean encoded size.
template <typename Encode>
void run(benchmark::State& state, Map map, Encode encode) {
    const std::vector<GrayImage>& all = tiles(map);
    std::vector<std::uint8_t> out;
    std::size_t i = 0;
    for (auto _ : state) {
        encode(all[i++ % all.size()].view(), out);
        benchmark::DoNotOptimize(out.data());
    }
    double bytes = 0;
    for (const GrayImage& tile : all) {
        encode(tile.view(), out);
        bytes += double(out.size());
    }
    state.SetItemsProcessed(std::int64_t(state.iterations()) * kTile * kTile);
    state.counters["bytes"] = bytes / double(all.size());
}

void BM_RleEncode(benchmark::State& state, Map map) {
    run(state, map, [](ConstGrayView tile, std::vector<std::uint8_t>& out) { encode_rle(tile, out); });
}
BENCHMARK_CAPTURE(BM_RleEncode, real, Map::Real);
BENCHMARK_CAPTURE(BM_RleEncode, sparse, Map::Sparse);
BENCHMARK_CAPTURE(BM_RleEncode, noise, Map::Noise);

void BM_RleDecode(benchmark::State& state, Map map) {
    std::vector<std::vector<std::uint8_t>> frames;
    for (const GrayImage& tile : tiles(map)) encode_rle(tile.view(), frames.emplace_back());
    std::size_t i = 0;
    for (auto _ : state) {
        const GrayImage tile = decode_rle_gray(frames[i++ % frames.size()], kTile, kTile);
        benchmark::DoNotOptimize(tile.data());
    }
    state.SetItemsProcessed(std::int64_t(state.iterations()) * kTile * kTile);
}
BENCHMARK_CAPTURE(BM_RleDecode, real, Map::Real);
BENCHMARK_CAPTURE(BM_RleDecode, sparse, Map::Sparse);
BENCHMARK_CAPTURE(BM_RleDecode, noise, Map::Noise);

void BM_NativeCopy(benchmark::State& state, Map map) {
    run(state, map, [](ConstGrayView tile, std::vector<std::uint8_t>& out) {
        out.resize(tile.pixel_count());
        for (int y = 0; y < tile.height(); ++y)
            std::memcpy(out.data() + std::size_t(y) * std::size_t(tile.width()), tile.row(y),
                        std::size_t(tile.width()));
    });
}
BENCHMARK_CAPTURE(BM_NativeCopy, real, Map::Real);

void BM_J2kLosslessEncode(benchmark::State& state, Map map) {
    run(state, map, [](ConstGrayView tile, std::vector<std::uint8_t>& out) { out = encode_j2k(tile); });
}
BENCHMARK_CAPTURE(BM_J2kLosslessEncode, real, Map::Real);
BENCHMARK_CAPTURE(BM_J2kLosslessEncode, sparse, Map::Sparse);

void BM_Htj2kLosslessEncode(benchmark::State& state, Map map) {
    run(state, map, [](ConstGrayView tile, std::vector<std::uint8_t>& out) { out = encode_htj2k(tile); });
}
BENCHMARK_CAPTURE(BM_Htj2kLosslessEncode, real, Map::Real);
BENCHMARK_CAPTURE(BM_Htj2kLosslessEncode, sparse, Map::Sparse);

}  // namespace
}  // namespace scalestain
