// Throughput of 2x2 subsampling and of the streaming pyramid builder. items_per_second counts INPUT
// pixels (start-level pixels for the builder), so it reads directly as input pixels per second.
#include <benchmark/benchmark.h>

#include <random>

#include "pipeline/pyramid_builder.hpp"
#include "pipeline/subsample.hpp"
#include "pipeline/base/thread_pool.hpp"

namespace scalestain {
namespace {

GrayImage sparse_map(int width, int height, unsigned seed) {
    std::mt19937 rng(seed);
    GrayImage image(width, height);
    for (int i = 0; i < width * height; ++i) image.data()[i] = (rng() % 64 == 0) ? std::uint8_t(rng()) : 0;
    return image;
}

void BM_MaxSubsample(benchmark::State& state) {
    const int w = int(state.range(0)), h = int(state.range(1));
    const GrayImage src = sparse_map(w, h, 1);
    GrayImage dst(half_size(w), half_size(h));
    for (auto _ : state) {
        max_subsample_2x2(src.view(), dst.view());
        benchmark::DoNotOptimize(dst.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations() * std::int64_t(w) * h);
}
BENCHMARK(BM_MaxSubsample)->Args({256, 256})->Args({4096, 256})->Args({255, 255});

void BM_MeanSubsampleRgb(benchmark::State& state) {
    const int w = int(state.range(0)), h = int(state.range(1));
    std::mt19937 rng(2);
    RgbImage src(w, h);
    for (int i = 0; i < w * h; ++i) src.data()[i] = {std::uint8_t(rng()), std::uint8_t(rng()), std::uint8_t(rng())};
    RgbImage dst(half_size(w), half_size(h));
    for (auto _ : state) {
        mean_subsample_2x2(src.view(), dst.view());
        benchmark::DoNotOptimize(dst.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(state.iterations() * std::int64_t(w) * h);
}
BENCHMARK(BM_MeanSubsampleRgb)->Args({256, 256})->Args({4096, 256});

struct DiscardingSink : TileSink {
    std::uint64_t tiles = 0;
    void write_tile(const PyramidTile& tile) override {
        benchmark::DoNotOptimize(tile.pixels.data());
        ++tiles;
    }
};

// An 8192x8192 map streamed in 256-row strips (the same synthetic strip every time), all levels emitted.
void BM_PyramidBuilder(benchmark::State& state) {
    constexpr int kSize = 8192, kTile = 256;
    ThreadPool pool(unsigned(state.range(0)));
    const GrayImage strip = sparse_map(kSize, kTile, 3);
    for (auto _ : state) {
        DiscardingSink sink;
        PyramidBuilder builder({kSize, kSize, kTile, kTile}, sink, pool);
        while (!builder.complete()) builder.feed(strip.view());
        benchmark::DoNotOptimize(sink.tiles);
    }
    state.SetItemsProcessed(state.iterations() * std::int64_t(kSize) * kSize);
}
BENCHMARK(BM_PyramidBuilder)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scalestain
