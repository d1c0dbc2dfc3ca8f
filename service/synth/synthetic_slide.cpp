#include "service/synth/synthetic_slide.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <string>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

// Every random quantity is a hash of (key, integer coordinates): no generator state, so any pixel, cell
// or object can be produced on its own, in any order.
constexpr std::uint64_t kGolden = 0x9e3779b97f4a7c15ULL;

inline std::uint64_t mix64(std::uint64_t z) {  // splitmix64 finaliser
    z += kGolden;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

inline std::uint64_t hash3(std::uint64_t key, std::int64_t a, std::int64_t b, std::uint64_t c = 0) {
    return mix64(mix64(mix64(key + std::uint64_t(a)) + std::uint64_t(b)) + c);
}

inline float unit24(std::uint64_t h) { return float(h >> 40) * 0x1.0p-24f; }   // [0, 1)
inline double unit53(std::uint64_t h) { return double(h >> 11) * 0x1.0p-53; }  // [0, 1)
inline float unit16(std::uint64_t h, int part) { return float((h >> (16 * part)) & 0xFFFF) * 0x1.0p-16f; }

inline std::int64_t floor_div(std::int64_t a, std::int64_t b) {
    const std::int64_t q = a / b;
    return (a % b != 0 && (a < 0) != (b < 0)) ? q - 1 : q;
}

inline float lerp(float a, float b, float t) { return a + (b - a) * t; }

// Smoothstepped position of coordinate v inside lattice interval `index` of size `scale`, at pixel centre.
inline float smooth_fraction(std::int64_t v, std::int64_t index, int scale) {
    const float t = (float(v - index * scale) + 0.5f) / float(scale);
    return t * t * (3.0f - 2.0f * t);
}

inline float lattice_value(std::uint64_t key, std::int64_t ix, std::int64_t iy) { return unit24(hash3(key, ix, iy)); }

// Value-noise lattice column ix interpolated vertically to the row whose lattice interval is iy.
inline float lattice_column(std::uint64_t key, std::int64_t ix, std::int64_t iy, float fy) {
    return lerp(lattice_value(key, ix, iy), lattice_value(key, ix, iy + 1), fy);
}

// Nuclei: one candidate per kNucleusPitch square, present with kNucleusOccupancy; a jittered grid looks
// like packed cells and needs no per-cell counts.
constexpr int kNucleusPitch = 20;
constexpr float kNucleusOccupancy = 0.5f;
constexpr float kNucleusMinRadius = 2.5f;
constexpr float kNucleusMaxRadius = 5.5f;
constexpr float kNucleusMinStrength = 0.45f;
constexpr float kNucleusMaxStrength = 0.85f;
constexpr int kNucleusReach = 6;  // ceil(max radius + 0.5): farthest pixel a nucleus touches

constexpr float kDabMaxAspect = 1.6f;
constexpr float kDabEdge = 0.35f;         // outer fraction of the elliptic radius over which DAB fades out
constexpr int kMaxObjectsPerCell = 1023;  // ids keep 10 bits for the index inside the cell
constexpr int kIdIndexBits = 10;

// Tissue weight rises from 0 to 1 over this span of the noise value (tens of pixels at the default scale).
constexpr float kTissueBand = 0.04f;
constexpr int kCalibrationSamples = 1 << 16;

// Beer-Lambert through a table: OD quantised to 1/1024 keeps the error under 0.3 intensity levels.
constexpr int kOdStepsPerUnit = 1024;
constexpr int kOdTableSize = 4 * kOdStepsPerUnit + 1;  // OD 0 .. 4; darker is 0 after rounding anyway

const std::array<float, kOdTableSize>& intensity_of_od() {
    static const std::array<float, kOdTableSize> table = [] {
        std::array<float, kOdTableSize> t{};
        for (int i = 0; i < kOdTableSize; ++i)
            t[std::size_t(i)] = float(255.0 * std::pow(10.0, -double(i) / kOdStepsPerUnit));
        return t;
    }();
    return table;
}

// Rasterising is done in bands of at most this many pixels, which bounds render()'s memory.
constexpr std::int64_t kBandPixels = 1 << 18;

constexpr std::uint64_t kSaltTissue0 = 0x7469737375653030ULL;
constexpr std::uint64_t kSaltTissue1 = 0x7469737375653131ULL;
constexpr std::uint64_t kSaltNucleus = 0x6e75636c65757373ULL;
constexpr std::uint64_t kSaltDab = 0x6461626f626a6563ULL;
constexpr std::uint64_t kSaltNoise = 0x6e6f697365707978ULL;
constexpr std::uint64_t kCalibrationKey = 0x63616c6962726174ULL;

[[noreturn]] void invalid(const std::string& what) {
    throw Error(ErrorCode::InvalidArgument, "synthetic slide: " + what);
}

void require_range(double value, double lo, double hi, const char* name) {
    if (!(value >= lo && value <= hi))
        invalid(std::string(name) + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                std::to_string(value));
}

OdVector normalised(const OdVector& v, const char* name) {
    double norm2 = 0.0;
    for (float c : v) {
        if (!std::isfinite(c) || c < 0.0f) invalid(std::string(name) + " components must be finite and >= 0");
        norm2 += double(c) * double(c);
    }
    if (norm2 <= 0.0) invalid(std::string(name) + " must not be the zero vector");
    const double inv = 1.0 / std::sqrt(norm2);
    return {float(v[0] * inv), float(v[1] * inv), float(v[2] * inv)};
}

// Poisson count by inversion of its distribution function at u.
int poisson(double mean, double u) {
    double p = std::exp(-mean);
    double cdf = p;
    int k = 0;
    while (u > cdf && k < kMaxObjectsPerCell) {
        ++k;
        p *= mean / k;
        cdf += p;
    }
    return k;
}

}  // namespace

struct SyntheticSlide::Scratch {
    std::vector<float> weight, hem, dab;
    std::array<std::vector<int>, 2> column_of_x;
    std::array<std::vector<float>, 2> fraction_of_x;
    std::array<std::vector<float>, 2> columns;
};

SyntheticSlide::SyntheticSlide(const SyntheticSlideParams& params) : params_(params) {
    const auto& p = params;
    require_range(p.width, 1, 1 << 24, "width");
    require_range(p.height, 1, 1 << 24, "height");
    require_range(p.dab_objects_per_megapixel, 0.0, 5000.0, "dab_objects_per_megapixel");
    require_range(p.dab_min_radius, 1.0, 64.0, "dab_min_radius");
    require_range(p.dab_max_radius, p.dab_min_radius, 64.0, "dab_max_radius");
    if (!(p.dab_min_strength > 0.0f)) invalid("dab_min_strength must be > 0");
    require_range(p.dab_min_strength, 0.0, 3.0, "dab_min_strength");
    require_range(p.dab_max_strength, p.dab_min_strength, 3.0, "dab_max_strength");
    require_range(p.tissue_fraction, 0.0, 1.0, "tissue_fraction");
    require_range(p.tissue_scale, 16, 1 << 20, "tissue_scale");
    require_range(p.counterstain, 0.0, 2.0, "counterstain");
    require_range(p.noise_amplitude, 0.0, 32.0, "noise_amplitude");
    params_.hematoxylin_od = normalised(p.hematoxylin_od, "hematoxylin_od");
    params_.dab_od = normalised(p.dab_od, "dab_od");

    cell_columns_ = int((p.width + kCellSize - 1) / kCellSize);
    cell_rows_ = int((p.height + kCellSize - 1) / kCellSize);
    candidates_per_cell_ = p.dab_objects_per_megapixel * double(kCellSize) * double(kCellSize) * 1e-6;

    const std::uint64_t seed_key = mix64(p.seed);
    // The second octave roughens blob borders at a quarter of the blob scale.
    octaves_[0] = {p.tissue_scale, 0.75f, mix64(seed_key ^ kSaltTissue0)};
    octaves_[1] = {std::max(4, p.tissue_scale / 4), 0.25f, mix64(seed_key ^ kSaltTissue1)};
    nucleus_key_ = mix64(seed_key ^ kSaltNucleus);
    dab_key_ = mix64(seed_key ^ kSaltDab);
    noise_key_ = mix64(seed_key ^ kSaltNoise);

    // The threshold giving the requested tissue fraction is a quantile of the noise's marginal
    // distribution, which does not depend on the seed: sample it once from a fixed key.
    if (p.tissue_fraction >= 1.0) {
        tissue_low_ = -10.0f;  // noise is in [0, 1]: weight 1 everywhere
    } else if (p.tissue_fraction <= 0.0) {
        tissue_low_ = 10.0f;
    } else {
        std::vector<float> samples(kCalibrationSamples);
        for (int i = 0; i < kCalibrationSamples; ++i) {
            float n = 0.0f;
            for (std::size_t o = 0; o < octaves_.size(); ++o) {
                const std::uint64_t h0 = hash3(kCalibrationKey, i, std::int64_t(o), 0);
                const std::uint64_t h1 = hash3(kCalibrationKey, i, std::int64_t(o), 1);
                const std::uint64_t h2 = hash3(kCalibrationKey, i, std::int64_t(o), 2);
                const auto smooth = [](float t) { return t * t * (3.0f - 2.0f * t); };
                const float c0 = lerp(unit24(h0), unit24(h0 << 24), smooth(unit16(h2, 0)));
                const float c1 = lerp(unit24(h1), unit24(h1 << 24), smooth(unit16(h2, 0)));
                n += octaves_[o].weight * lerp(c0, c1, smooth(unit16(h2, 1)));
            }
            samples[std::size_t(i)] = n;
        }
        const auto rank = std::size_t(
            std::clamp((1.0 - p.tissue_fraction) * kCalibrationSamples, 0.0, double(kCalibrationSamples - 1)));
        std::nth_element(samples.begin(), samples.begin() + std::ptrdiff_t(rank), samples.end());
        tissue_low_ = samples[rank] - kTissueBand;
    }
}

float SyntheticSlide::tissue_weight_from_noise(float noise) const {
    return std::clamp((noise - tissue_low_) / kTissueBand, 0.0f, 1.0f);
}

// Same arithmetic, in the same order, as the row evaluation in rasterise(), so that in_tissue() and the
// drawn tissue weight agree.
float SyntheticSlide::tissue_noise_at(int x, int y) const {
    float n = 0.0f;
    for (const TissueOctave& o : octaves_) {
        const std::int64_t iy = floor_div(y, o.scale);
        const std::int64_t ix = floor_div(x, o.scale);
        const float fy = smooth_fraction(y, iy, o.scale);
        const float c0 = lattice_column(o.key, ix, iy, fy);
        const float c1 = lattice_column(o.key, ix + 1, iy, fy);
        n += o.weight * lerp(c0, c1, smooth_fraction(x, ix, o.scale));
    }
    return n;
}

template <typename Visit>
void SyntheticSlide::visit_cell(int cx, int cy, Visit&& visit) const {
    if (cx < 0 || cy < 0 || cx >= cell_columns_ || cy >= cell_rows_ || candidates_per_cell_ <= 0.0) return;
    const int count = poisson(candidates_per_cell_, unit53(hash3(dab_key_, cx, cy, 0)));
    const auto& p = params_;
    const std::uint64_t cell_id = (std::uint64_t(cy) * std::uint64_t(cell_columns_) + std::uint64_t(cx))
                                  << kIdIndexBits;
    for (int k = 0; k < count; ++k) {
        const std::uint64_t h = hash3(dab_key_, cx, cy, std::uint64_t(k) + 1);
        static_assert(kCellSize == 256, "the centre offsets take 8 bits each");
        const int x = cx * kCellSize + int(h & 0xFF);
        const int y = cy * kCellSize + int((h >> 8) & 0xFF);
        if (x >= p.width || y >= p.height) continue;
        if (tissue_weight_from_noise(tissue_noise_at(x, y)) < 1.0f) continue;
        const std::uint64_t shape = mix64(h);
        DabObject obj;
        obj.id = cell_id | std::uint64_t(k);
        obj.x = x;
        obj.y = y;
        obj.radius = lerp(p.dab_min_radius, p.dab_max_radius, unit16(shape, 0));
        obj.minor_radius = obj.radius / lerp(1.0f, kDabMaxAspect, unit16(shape, 1));
        obj.angle = float(std::numbers::pi) * unit16(shape, 2);
        obj.peak_concentration = lerp(p.dab_min_strength, p.dab_max_strength, unit16(shape, 3));
        visit(obj);
    }
}

void SyntheticSlide::rasterise(int x0, int y0, int w, int h, Scratch& s) const {
    const std::size_t area = std::size_t(w) * std::size_t(h);
    s.weight.assign(area, 0.0f);
    s.hem.assign(area, 0.0f);
    s.dab.assign(area, 0.0f);
    const int x1 = x0 + w;
    const int y1 = y0 + h;

    // Tissue weight, row by row: lattice columns are interpolated to the row once, then along x.
    std::array<std::int64_t, 2> first_column{};
    for (std::size_t o = 0; o < octaves_.size(); ++o) {
        const int scale = octaves_[o].scale;
        first_column[o] = floor_div(x0, scale);
        const std::int64_t last = floor_div(x1 - 1, scale);
        s.columns[o].resize(std::size_t(last - first_column[o] + 2));
        s.column_of_x[o].resize(std::size_t(w));
        s.fraction_of_x[o].resize(std::size_t(w));
        for (int i = 0; i < w; ++i) {
            const std::int64_t ix = floor_div(x0 + i, scale);
            s.column_of_x[o][std::size_t(i)] = int(ix - first_column[o]);
            s.fraction_of_x[o][std::size_t(i)] = smooth_fraction(x0 + i, ix, scale);
        }
    }
    for (int j = 0; j < h; ++j) {
        const int y = y0 + j;
        for (std::size_t o = 0; o < octaves_.size(); ++o) {
            const TissueOctave& oct = octaves_[o];
            const std::int64_t iy = floor_div(y, oct.scale);
            const float fy = smooth_fraction(y, iy, oct.scale);
            for (std::size_t k = 0; k < s.columns[o].size(); ++k)
                s.columns[o][k] = lattice_column(oct.key, first_column[o] + std::int64_t(k), iy, fy);
        }
        float* weight = s.weight.data() + std::size_t(j) * std::size_t(w);
        for (int i = 0; i < w; ++i) {
            float n = 0.0f;
            for (std::size_t o = 0; o < octaves_.size(); ++o) {
                const int c = s.column_of_x[o][std::size_t(i)];
                n += octaves_[o].weight * lerp(s.columns[o][std::size_t(c)], s.columns[o][std::size_t(c) + 1],
                                               s.fraction_of_x[o][std::size_t(i)]);
            }
            weight[i] = tissue_weight_from_noise(n);
        }
    }

    // Nuclei, in row-major order of their grid squares so that sums do not depend on the band.
    const std::int64_t nj0 = floor_div(y0 - kNucleusReach, kNucleusPitch);
    const std::int64_t nj1 = floor_div(y1 - 1 + kNucleusReach, kNucleusPitch);
    const std::int64_t ni0 = floor_div(x0 - kNucleusReach, kNucleusPitch);
    const std::int64_t ni1 = floor_div(x1 - 1 + kNucleusReach, kNucleusPitch);
    for (std::int64_t nj = nj0; nj <= nj1; ++nj) {
        for (std::int64_t ni = ni0; ni <= ni1; ++ni) {
            const std::uint64_t hn = hash3(nucleus_key_, ni, nj);
            if (unit16(hn, 0) >= kNucleusOccupancy) continue;
            const std::int64_t cx = ni * kNucleusPitch + std::int64_t(unit16(hn, 1) * kNucleusPitch);
            const std::int64_t cy = nj * kNucleusPitch + std::int64_t(unit16(hn, 2) * kNucleusPitch);
            const std::uint64_t hs = mix64(hn);
            const float radius = lerp(kNucleusMinRadius, kNucleusMaxRadius, unit16(hs, 0));
            const float strength = lerp(kNucleusMinStrength, kNucleusMaxStrength, unit16(hs, 1));
            const std::int64_t py0 = std::max<std::int64_t>(cy - kNucleusReach, y0);
            const std::int64_t py1 = std::min<std::int64_t>(cy + kNucleusReach, y1 - 1);
            const std::int64_t px0 = std::max<std::int64_t>(cx - kNucleusReach, x0);
            const std::int64_t px1 = std::min<std::int64_t>(cx + kNucleusReach, x1 - 1);
            for (std::int64_t py = py0; py <= py1; ++py) {
                float* hem = s.hem.data() + std::size_t(py - y0) * std::size_t(w);
                const float dy = float(py - cy);
                for (std::int64_t px = px0; px <= px1; ++px) {
                    const float dx = float(px - cx);
                    const float cover = radius + 0.5f - std::sqrt(dx * dx + dy * dy);
                    if (cover > 0.0f) hem[px - x0] += strength * std::min(cover, 1.0f);
                }
            }
        }
    }

    // DAB objects, cell by cell in row-major order, then by index inside the cell.
    const int reach = int(std::ceil(params_.dab_max_radius));
    const int cy0 = int(floor_div(y0 - reach, kCellSize));
    const int cy1 = int(floor_div(y1 - 1 + reach, kCellSize));
    const int cx0 = int(floor_div(x0 - reach, kCellSize));
    const int cx1 = int(floor_div(x1 - 1 + reach, kCellSize));
    const auto draw = [&](const DabObject& obj) {
        const int r = int(obj.radius);  // |offset| < radius for any covered pixel
        const int py0 = std::max(obj.y - r, y0), py1 = std::min(obj.y + r, y1 - 1);
        const int px0 = std::max(obj.x - r, x0), px1 = std::min(obj.x + r, x1 - 1);
        if (py0 > py1 || px0 > px1) return;
        const float c = std::cos(obj.angle), sn = std::sin(obj.angle);
        const float inv_a = 1.0f / obj.radius, inv_b = 1.0f / obj.minor_radius;
        for (int py = py0; py <= py1; ++py) {
            float* dab = s.dab.data() + std::size_t(py - y0) * std::size_t(w);
            const float dv = float(py - obj.y);
            for (int px = px0; px <= px1; ++px) {
                const float du = float(px - obj.x);
                const float u = (du * c + dv * sn) * inv_a;
                const float v = (dv * c - du * sn) * inv_b;
                const float rho2 = u * u + v * v;
                if (rho2 < 1.0f)
                    dab[px - x0] += obj.peak_concentration * std::min(1.0f, (1.0f - std::sqrt(rho2)) / kDabEdge);
            }
        }
    };
    for (int cy = cy0; cy <= cy1; ++cy)
        for (int cx = cx0; cx <= cx1; ++cx) visit_cell(cx, cy, draw);

    const float counterstain = params_.counterstain;
    for (std::size_t i = 0; i < area; ++i) {
        s.hem[i] = s.weight[i] * (counterstain + s.hem[i]);
        s.dab[i] = s.weight[i] * s.dab[i];
    }
}

void SyntheticSlide::render(int x, int y, RgbView out) const {
    const Rgb8 white{255, 255, 255};
    const int w = out.width(), h = out.height();
    if (out.empty()) return;
    const std::int64_t in_x0 = std::max<std::int64_t>(x, 0);
    const std::int64_t in_x1 = std::min<std::int64_t>(std::int64_t(x) + w, params_.width);
    const std::int64_t in_y0 = std::max<std::int64_t>(y, 0);
    const std::int64_t in_y1 = std::min<std::int64_t>(std::int64_t(y) + h, params_.height);
    const bool any_inside = in_x0 < in_x1 && in_y0 < in_y1;
    const bool all_inside = in_x0 == x && in_y0 == y && in_x1 == std::int64_t(x) + w && in_y1 == std::int64_t(y) + h;
    for (int j = 0; j < h && !all_inside; ++j) {
        const std::int64_t sy = std::int64_t(y) + j;
        Rgb8* row = out.row(j);
        for (int i = 0; i < w; ++i) {
            const std::int64_t sx = std::int64_t(x) + i;
            if (!any_inside || sy < in_y0 || sy >= in_y1 || sx < in_x0 || sx >= in_x1) row[i] = white;
        }
    }
    if (!any_inside) return;

    const auto& table = intensity_of_od();
    const OdVector& hv = params_.hematoxylin_od;
    const OdVector& dv = params_.dab_od;
    const float amplitude = params_.noise_amplitude;
    const float noise_step = 2.0f * amplitude / 255.0f;
    const int in_w = int(in_x1 - in_x0);
    const int band_rows = int(std::clamp<std::int64_t>(kBandPixels / in_w, 1, in_y1 - in_y0));
    Scratch scratch;
    for (std::int64_t by = in_y0; by < in_y1; by += band_rows) {
        const int bh = int(std::min<std::int64_t>(band_rows, in_y1 - by));
        rasterise(int(in_x0), int(by), in_w, bh, scratch);
        for (int j = 0; j < bh; ++j) {
            const std::uint32_t sy = std::uint32_t(by + j);
            Rgb8* row = out.row(int(by + j - y)) + (in_x0 - x);
            const float* hem = scratch.hem.data() + std::size_t(j) * std::size_t(in_w);
            const float* dab = scratch.dab.data() + std::size_t(j) * std::size_t(in_w);
            for (int i = 0; i < in_w; ++i) {
                const std::uint32_t sx = std::uint32_t(in_x0 + i);
                const std::uint64_t noise = mix64(noise_key_ ^ ((std::uint64_t(sy) << 32) | sx));
                std::uint8_t channel[3];
                for (int c = 0; c < 3; ++c) {
                    const float od = hem[i] * hv[std::size_t(c)] + dab[i] * dv[std::size_t(c)];
                    const int step = std::min(int(od * float(kOdStepsPerUnit) + 0.5f), kOdTableSize - 1);
                    const float n = float((noise >> (8 * c)) & 0xFF) * noise_step - amplitude;
                    const float value = table[std::size_t(step)] + n;
                    channel[c] = std::uint8_t(std::clamp(int(value + 0.5f), 0, 255));
                }
                row[i] = Rgb8{channel[0], channel[1], channel[2]};
            }
        }
    }
}

StainConcentrations SyntheticSlide::concentrations_at(int x, int y) const {
    if (x < 0 || y < 0 || x >= params_.width || y >= params_.height)
        invalid("pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") is outside the slide");
    Scratch scratch;
    rasterise(x, y, 1, 1, scratch);
    return {scratch.hem[0], scratch.dab[0]};
}

bool SyntheticSlide::in_tissue(int x, int y) const {
    if (x < 0 || y < 0 || x >= params_.width || y >= params_.height)
        invalid("pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") is outside the slide");
    return tissue_weight_from_noise(tissue_noise_at(x, y)) >= 1.0f;
}

std::vector<DabObject> SyntheticSlide::objects_in(int x, int y, int w, int h, ObjectSelection selection) const {
    if (w < 0 || h < 0) invalid("object query size " + std::to_string(w) + " x " + std::to_string(h) + " is negative");
    const std::int64_t x0 = std::max<std::int64_t>(x, 0);
    const std::int64_t y0 = std::max<std::int64_t>(y, 0);
    const std::int64_t x1 = std::min<std::int64_t>(std::int64_t(x) + w, params_.width);
    const std::int64_t y1 = std::min<std::int64_t>(std::int64_t(y) + h, params_.height);
    std::vector<DabObject> found;
    if (x0 >= x1 || y0 >= y1) return found;
    const int reach = selection == ObjectSelection::Overlapping ? int(std::ceil(params_.dab_max_radius)) : 0;
    const int cy0 = int(floor_div(y0 - reach, kCellSize)), cy1 = int(floor_div(y1 - 1 + reach, kCellSize));
    const int cx0 = int(floor_div(x0 - reach, kCellSize)), cx1 = int(floor_div(x1 - 1 + reach, kCellSize));
    const auto keep = [&](const DabObject& obj) {
        if (selection == ObjectSelection::CentreInside) {
            if (obj.x >= x0 && obj.x < x1 && obj.y >= y0 && obj.y < y1) found.push_back(obj);
            return;
        }
        const double dx = double(std::max<std::int64_t>({x0 - obj.x, 0, obj.x - (x1 - 1)}));
        const double dy = double(std::max<std::int64_t>({y0 - obj.y, 0, obj.y - (y1 - 1)}));
        if (dx * dx + dy * dy <= double(obj.radius) * double(obj.radius)) found.push_back(obj);
    };
    for (int cy = cy0; cy <= cy1; ++cy)
        for (int cx = cx0; cx <= cx1; ++cx) visit_cell(cx, cy, keep);
    return found;
}

void SyntheticSlide::for_each_object(int first_row, int end_row,
                                     const std::function<void(const DabObject&)>& visit) const {
    if (first_row < 0 || end_row > cell_rows_ || first_row > end_row)
        invalid("cell rows [" + std::to_string(first_row) + ", " + std::to_string(end_row) + ") are not within [0, " +
                std::to_string(cell_rows_) + "]");
    for (int cy = first_row; cy < end_row; ++cy)
        for (int cx = 0; cx < cell_columns_; ++cx) visit_cell(cx, cy, visit);
}

}  // namespace scalestain
