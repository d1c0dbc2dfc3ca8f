// Throughput of the synthetic slide generator: 256 x 256 tiles of a 16384 x 16384 slide, visited in
// row-major order (each thread its own share of tiles), and the ground-truth enumeration of a large slide.
#include <benchmark/benchmark.h>

#include <cstdint>

#include "service/synth/synthetic_slide.hpp"

namespace {

using scalestain::RgbImage;
using scalestain::SyntheticSlide;
using scalestain::SyntheticSlideParams;

constexpr int kSlideSize = 16384;
constexpr int kTile = 256;
constexpr int kTilesPerRow = kSlideSize / kTile;

const SyntheticSlide& default_slide() {
    static const SyntheticSlide slide([] {
        SyntheticSlideParams p;
        p.width = kSlideSize;
        p.height = kSlideSize;
        return p;
    }());
    return slide;
}

void BM_RenderTiles(benchmark::State& state) {
    const SyntheticSlide& slide = default_slide();
    RgbImage tile(kTile, kTile);
    std::int64_t index = state.thread_index();
    for (auto _ : state) {
        const std::int64_t t = index % (kTilesPerRow * kTilesPerRow);
        slide.render(int(t % kTilesPerRow) * kTile, int(t / kTilesPerRow) * kTile, tile.view());
        benchmark::DoNotOptimize(tile.data());
        benchmark::ClobberMemory();
        index += state.threads();
    }
    state.SetItemsProcessed(state.iterations() * kTile * kTile);
}
BENCHMARK(BM_RenderTiles)->Threads(1)->Threads(2)->UseRealTime()->Unit(benchmark::kMicrosecond);

// Streaming the ground truth of a 50000 x 50000 slide at the default density; items = objects.
void BM_EnumerateObjects(benchmark::State& state) {
    SyntheticSlideParams p;
    p.width = 50000;
    p.height = 50000;
    const SyntheticSlide slide(p);
    std::int64_t objects = 0;
    for (auto _ : state) {
        slide.for_each_object([&](const scalestain::DabObject& o) {
            benchmark::DoNotOptimize(o.id);
            ++objects;
        });
    }
    state.SetItemsProcessed(objects);
}
BENCHMARK(BM_EnumerateObjects)->Unit(benchmark::kMillisecond);

}  // namespace
