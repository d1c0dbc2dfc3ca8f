#include "pipeline/stain_estimation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr double kDegrees = 180.0 / std::numbers::pi;

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

// Degrees between two directions (either sign of a vector is the same stain).
double angle_between(const Vec3& a, const Vec3& b) {
    const double c = std::abs(dot(a, b)) / (norm(a) * norm(b));
    return std::acos(std::min(1.0, c)) * kDegrees;
}

std::string decimal(double v, int digits = 1) {
    char text[32];
    std::snprintf(text, sizeof text, "%.*f", digits, v);
    return text;
}

// OD of every 8-bit value, as the Deconvolver computes it.
std::array<double, 256> od_table() {
    std::array<double, 256> t{};
    for (int i = 0; i < 256; ++i) t[std::size_t(i)] = -std::log10(std::max(i, 1) / 255.0);
    return t;
}

// Calls fn(od) for the pixels of the fixed grid that leaves at most max_pixels of `sample`.
template <typename Fn>
void for_each_sampled(ConstRgbView sample, std::size_t max_pixels, Fn&& fn) {
    static const std::array<double, 256> od = od_table();
    const std::size_t n = sample.pixel_count();
    int stride = 1;
    while (max_pixels > 0 && n / (std::size_t(stride) * std::size_t(stride)) > max_pixels) ++stride;
    for (int y = 0; y < sample.height(); y += stride) {
        const Rgb8* row = sample.row(y);
        for (int x = 0; x < sample.width(); x += stride) {
            const Rgb8 p = row[x];
            fn(Vec3{od[p.r], od[p.g], od[p.b]});
        }
    }
}

// Eigenvalues and eigenvectors (columns of v) of a symmetric 3x3 matrix by cyclic Jacobi rotations:
// exact to rounding, a fixed sequence of operations, no library.
void symmetric_eigen(Mat3 a, Vec3& values, Mat3& v) {
    v = {Vec3{1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, 0, 1}};
    for (int sweep = 0; sweep < 50; ++sweep) {
        const double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if (off < 1e-30) break;
        for (int p = 0; p < 2; ++p)
            for (int q = p + 1; q < 3; ++q) {
                if (a[p][q] == 0.0) continue;
                const double theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                const double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
                const double c = 1.0 / std::sqrt(t * t + 1.0);
                const double s = t * c;
                for (int k = 0; k < 3; ++k) {  // a = a * J
                    const double akp = a[k][p], akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (int k = 0; k < 3; ++k) {  // a = J^T * a
                    const double apk = a[p][k], aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for (int k = 0; k < 3; ++k) {
                    const double vkp = v[k][p], vkq = v[k][q];
                    v[k][p] = c * vkp - s * vkq;
                    v[k][q] = s * vkp + c * vkq;
                }
            }
    }
    values = {a[0][0], a[1][1], a[2][2]};
}

// The q-th quantile (0..1) of `values` as an order statistic: the element at floor(q * (n - 1)).
double order_statistic(std::vector<double>& values, double q) {
    const auto k = std::size_t(std::floor(q * double(values.size() - 1)));
    std::nth_element(values.begin(), values.begin() + std::ptrdiff_t(k), values.end());
    return values[k];
}

StainEstimate fallback(const StainMatrix& preset, std::string reason, std::size_t tissue = 0, double spread = 0) {
    StainEstimate e{preset, VectorSource::Preset, {0.0, 0.0}, spread, tissue, std::move(reason)};
    return e;
}

// A direction with negative components clipped (absorbance is not negative; a component a little below 0 is
// noise in a channel the stain barely absorbs), made unit length; all zero when nothing is left.
Vec3 absorbing(Vec3 v) {
    if (v[0] + v[1] + v[2] < 0) v = {-v[0], -v[1], -v[2]};
    for (double& c : v) c = std::max(c, 0.0);
    const double len = norm(v);
    if (len == 0.0) return v;
    return {v[0] / len, v[1] / len, v[2] / len};
}

}  // namespace

std::string_view vector_source_name(VectorSource source) noexcept {
    return source == VectorSource::Estimated ? "estimated" : "preset";
}

StainEstimate estimate_stain_vectors(ConstRgbView sample, const StainMatrix& preset,
                                     const StainEstimateOptions& options) {
    std::vector<Vec3> od;
    for_each_sampled(sample, options.max_pixels, [&](const Vec3& v) { od.push_back(v); });
    return estimate_stain_vectors(od, preset, options);
}

StainEstimate estimate_stain_vectors(std::span<const Vec3> od, const StainMatrix& preset,
                                     const StainEstimateOptions& options) {
    if (!(options.percentile >= 0.0 && options.percentile < 50.0) || !(options.od_threshold >= 0.0) ||
        !(options.max_angle_degrees > 0.0) || !(options.min_spread_degrees >= 0.0))
        throw Error(ErrorCode::InvalidArgument, "stain estimate options out of range");
    if (preset.given_count() != 2)
        return fallback(preset, "the stain has " + std::to_string(preset.given_count()) +
                                    " vectors; the estimate finds the plane of two");

    // Mean and covariance of the tissue pixels' OD, one pass; the ODs are kept for the angles.
    std::vector<Vec3> tissue;
    for (const Vec3& v : od)
        if (v[0] > options.od_threshold && v[1] > options.od_threshold && v[2] > options.od_threshold)
            tissue.push_back(v);
    const std::size_t n = tissue.size();
    if (n < std::max<std::size_t>(options.min_pixels, 3))
        return fallback(preset,
                        "too little tissue: " + std::to_string(n) + " sampled pixels of OD above " +
                            decimal(options.od_threshold, 2) + ", at least " + std::to_string(options.min_pixels) +
                            " needed",
                        n);
    Vec3 mean{};
    for (const Vec3& v : tissue)
        for (int k = 0; k < 3; ++k) mean[k] += v[k];
    for (double& m : mean) m /= double(n);
    Mat3 cov{};
    for (const Vec3& v : tissue)
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) cov[r][c] += (v[r] - mean[r]) * (v[c] - mean[c]);
    for (Vec3& row : cov)
        for (double& v : row) v /= double(n - 1);

    Vec3 values{};
    Mat3 vectors{};
    symmetric_eigen(cov, values, vectors);
    std::array<int, 3> order{0, 1, 2};
    std::sort(order.begin(), order.end(), [&](int a, int b) { return values[a] > values[b]; });
    Vec3 e1{vectors[0][order[0]], vectors[1][order[0]], vectors[2][order[0]]};
    Vec3 e2{vectors[0][order[1]], vectors[1][order[1]], vectors[2][order[1]]};
    // Fixed signs: e1 along the tissue's mean OD, e2 towards the preset's second stain, so that the
    // smallest angles lie near the first stain.
    if (dot(e1, mean) < 0) e1 = {-e1[0], -e1[1], -e1[2]};
    const Mat3& given = preset.rows();
    const Vec3 towards{given[1][0] - given[0][0], given[1][1] - given[0][1], given[1][2] - given[0][2]};
    if (dot(e2, towards) < 0) e2 = {-e2[0], -e2[1], -e2[2]};

    std::vector<double> angles;
    angles.reserve(n);
    for (const Vec3& v : tissue) angles.push_back(std::atan2(dot(v, e2), dot(v, e1)));
    const double low = order_statistic(angles, options.percentile / 100.0);
    const double high = order_statistic(angles, 1.0 - options.percentile / 100.0);
    const double spread = (high - low) * kDegrees;
    if (spread < options.min_spread_degrees)
        return fallback(preset,
                        "one stain absent: the tissue's colours spread over " + decimal(spread) +
                            " degrees, at least " + decimal(options.min_spread_degrees) + " needed",
                        n, spread);
    auto direction = [&](double phi) {
        return absorbing(Vec3{std::cos(phi) * e1[0] + std::sin(phi) * e2[0],
                              std::cos(phi) * e1[1] + std::sin(phi) * e2[1],
                              std::cos(phi) * e1[2] + std::sin(phi) * e2[2]});
    };
    Vec3 first = direction(low), second = direction(high);
    if (norm(first) == 0.0 || norm(second) == 0.0)
        return fallback(preset, "an estimated vector absorbs in no channel", n, spread);
    // The preset's order: the assignment with the smaller sum of angles.
    if (angle_between(first, given[0]) + angle_between(second, given[1]) >
        angle_between(second, given[0]) + angle_between(first, given[1]))
        std::swap(first, second);
    const std::array<double, 2> angles_to_preset{angle_between(first, given[0]), angle_between(second, given[1])};
    const std::array<std::string, 3>& names = preset.channel_names();
    for (int s = 0; s < 2; ++s)
        if (angles_to_preset[std::size_t(s)] > options.max_angle_degrees)
            return fallback(preset,
                            "the estimated " + names[std::size_t(s)] + " vector lies " +
                                decimal(angles_to_preset[std::size_t(s)]) + " degrees from the preset's, over " +
                                decimal(options.max_angle_degrees) + ": the slide looks unlike this stain (an H&E " +
                                "slide under an H-DAB rule puts eosin there)",
                            n, spread);
    try {
        StainMatrix matrix({StainVector{names[0], first}, StainVector{names[1], second}}, kDefaultThirdVector);
        return StainEstimate{std::move(matrix), VectorSource::Estimated, angles_to_preset, spread, n, {}};
    } catch (const Error& e) {
        return fallback(preset, std::string("the estimated vectors make no stain matrix: ") + e.what(), n, spread);
    }
}

GateFloorEstimate estimate_gate_floor(ConstRgbView sample, const StainMatrix& matrix, std::size_t target,
                                      double fallback_floor, double od_background, const GateFloorOptions& options) {
    if (target >= std::size_t(matrix.given_count()) || matrix.given_count() < 2)
        throw Error(ErrorCode::InvalidArgument, "the gate's floor is estimated for a given stain with a counterstain");
    if (!(options.min_floor <= options.max_floor) || !(options.dominance > 0.0) || !(options.k >= 0.0))
        throw Error(ErrorCode::InvalidArgument, "gate floor estimate options out of range");
    const std::size_t counter = target == 0 ? 1 : 0;
    const Vec3 qt = matrix.inverse_column(target);
    const Vec3 qc = matrix.inverse_column(counter);
    std::vector<double> values;
    for_each_sampled(sample, options.max_pixels, [&](const Vec3& od) {
        const double c = dot(od, qc);
        const double t = dot(od, qt);
        if (c >= options.counterstain_od && t < options.dominance * c) values.push_back(t);
    });
    GateFloorEstimate e;
    e.floor = fallback_floor;
    e.pixels = values.size();
    if (values.size() < std::max<std::size_t>(options.min_pixels, 2)) {
        e.fallback_reason = "too little counterstain: " + std::to_string(values.size()) +
                            " sampled pixels where it dominates, at least " + std::to_string(options.min_pixels) +
                            " needed";
        return e;
    }
    e.median = order_statistic(values, 0.5);
    e.sigma = e.median - order_statistic(values, 0.15866);
    const double high = std::min(options.max_floor, od_background - 0.01);
    e.floor = std::clamp(e.median + options.k * e.sigma, std::min(options.min_floor, high), high);
    e.estimated = true;
    return e;
}

}  // namespace scalestain

namespace scalestain {

SlideStain estimate_slide_stain(ConstRgbView sample, const StainMatrix& preset, std::size_t channel,
                                const ImportanceGate& gate, const ImportanceRange& range, bool estimate_vectors,
                                bool estimate_floor) {
    SlideStain out{preset, gate, VectorSource::Preset, {0.0, 0.0}, false, {}, {}};
    if (estimate_vectors) {
        StainEstimate e = estimate_stain_vectors(sample, preset);
        out.vector_source = e.source;
        out.angles_degrees = e.angles_degrees;
        const std::array<std::string, 3>& names = preset.channel_names();
        const auto vector_text = [&](std::size_t s) {
            const Vec3& v = e.matrix.rows()[s];
            return names[s] + " " + decimal(v[0], 4) + "," + decimal(v[1], 4) + "," + decimal(v[2], 4) + " (" +
                   decimal(e.angles_degrees[s]) + " degrees from the preset's)";
        };
        if (e.source == VectorSource::Estimated)
            out.vector_note = "stain vectors estimated from " + std::to_string(e.tissue_pixels) +
                              " tissue pixels: " + vector_text(0) + ", " + vector_text(1);
        else out.vector_note = "stain vectors of the preset kept: " + e.fallback_reason;
        out.matrix = std::move(e.matrix);
    }
    if (estimate_floor && gate.kind == GateKind::Median) {
        if (channel < std::size_t(out.matrix.given_count()) && out.matrix.given_count() >= 2) {
            const GateFloorEstimate f =
                estimate_gate_floor(sample, out.matrix, channel, gate.od_floor, range.od_background);
            out.floor_estimated = f.estimated;
            out.gate.od_floor = f.floor;
            out.floor_note = f.estimated ? "gate floor " + decimal(f.floor, 3) + " estimated from " +
                                               std::to_string(f.pixels) + " counterstained pixels (median " +
                                               decimal(f.median, 3) + ", sigma " + decimal(f.sigma, 3) + ")"
                                         : "gate floor " + decimal(f.floor, 3) + " kept: " + f.fallback_reason;
        } else {
            out.floor_note = "gate floor " + decimal(gate.od_floor, 3) + " kept: the target is no given stain";
        }
    }
    return out;
}

}  // namespace scalestain
