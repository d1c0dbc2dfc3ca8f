#include "pipeline/stain_estimation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "pipeline/stain_presets.hpp"

namespace scalestain {
namespace {

constexpr double kPi = std::numbers::pi;

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 unit(const Vec3& a) {
    const double n = std::sqrt(dot(a, a));
    return {a[0] / n, a[1] / n, a[2] / n};
}
Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double angle_deg(const Vec3& a, const Vec3& b) {
    return std::acos(std::min(1.0, std::abs(dot(unit(a), unit(b))))) * 180.0 / kPi;
}
// `v` turned by `degrees` about the axis `v` x `towards` (away from or towards `towards`).
Vec3 rotated(const Vec3& v, const Vec3& towards, double degrees) {
    const Vec3 u = unit(v);
    const Vec3 w = unit(cross(cross(u, towards), u));  // in the plane of v and towards, perpendicular to v
    const double t = degrees * kPi / 180.0;
    return unit({u[0] * std::cos(t) + w[0] * std::sin(t), u[1] * std::cos(t) + w[1] * std::sin(t),
                 u[2] * std::cos(t) + w[2] * std::sin(t)});
}

// Noise-free OD of mixtures of two stains: a tenth of the pixels pure `a`, a tenth pure `b`, the rest mixed,
// at concentrations 2..3 (every channel's OD above the tissue threshold).
std::vector<Vec3> mixtures(const Vec3& a, const Vec3& b) {
    std::vector<Vec3> od;
    for (int i = 0; i < 5000; ++i) {
        const double strength = 2.0 + 1.0 * double(i % 97) / 96.0;
        double share = double(i % 101) / 100.0;  // of b
        if (i % 10 == 0) share = 0.0;
        if (i % 10 == 1) share = 1.0;
        od.push_back({strength * ((1 - share) * a[0] + share * b[0]), strength * ((1 - share) * a[1] + share * b[1]),
                      strength * ((1 - share) * a[2] + share * b[2])});
    }
    return od;
}

const StainMatrix& hdab() {
    static const StainMatrix m = preset_stain_matrix("H-DAB");
    return m;
}

TEST(StainEstimation, RecoversKnownVectorsExactlyFromNoiseFreeOd) {
    const Vec3 h = hdab().rows()[0], d = hdab().rows()[1];
    // Each turned away from the other (a slide whose stains differ more than the preset's) and towards it.
    for (const double turn : {-12.0, -7.0, 5.0, 9.0}) {
        const Vec3 true_h = rotated(h, d, turn), true_d = rotated(d, h, turn / 2);
        const StainEstimate e = estimate_stain_vectors(mixtures(true_h, true_d), hdab());
        ASSERT_EQ(e.source, VectorSource::Estimated) << e.fallback_reason;
        EXPECT_TRUE(e.fallback_reason.empty());
        EXPECT_LT(angle_deg(e.matrix.rows()[0], true_h), 1e-6) << "turn " << turn;
        EXPECT_LT(angle_deg(e.matrix.rows()[1], true_d), 1e-6) << "turn " << turn;
        EXPECT_NEAR(e.angles_degrees[0], std::abs(turn), 1e-6);
        EXPECT_NEAR(e.angles_degrees[1], std::abs(turn) / 2, 1e-6);
        EXPECT_EQ(e.matrix.channel_names()[0], "hematoxylin");
        EXPECT_EQ(e.matrix.channel_names()[1], "dab");
        // The third vector is the cross product, as the presets'.
        const Vec3 third = unit(cross(e.matrix.rows()[0], e.matrix.rows()[1]));
        EXPECT_LT(angle_deg(e.matrix.rows()[2], third), 1e-9);
        EXPECT_EQ(e.tissue_pixels, 5000u);
    }
}

TEST(StainEstimation, OrdersTheVectorsAsThePresetDoes) {
    // The stains of Giemsa come with methyl blue first: the data's order does not matter.
    const StainMatrix giemsa = preset_stain_matrix("Giemsa");
    const StainEstimate e = estimate_stain_vectors(mixtures(giemsa.rows()[1], giemsa.rows()[0]), giemsa);
    ASSERT_EQ(e.source, VectorSource::Estimated) << e.fallback_reason;
    EXPECT_LT(angle_deg(e.matrix.rows()[0], giemsa.rows()[0]), 1e-6);
    EXPECT_LT(angle_deg(e.matrix.rows()[1], giemsa.rows()[1]), 1e-6);
}

TEST(StainEstimation, TheSameSampleGivesTheSameVectors) {
    RgbImage image(300, 200);
    std::mt19937 rng(7);
    for (int y = 0; y < 200; ++y)
        for (int x = 0; x < 300; ++x) {
            const double ch = (rng() % 100) / 100.0, cd = x < 150 ? 0.0 : (rng() % 100) / 100.0;
            const Vec3 h = hdab().rows()[0], d = hdab().rows()[1];
            auto channel = [&](int k) {
                return std::uint8_t(
                    std::lround(255.0 * std::pow(10.0, -(ch * h[std::size_t(k)] + cd * d[std::size_t(k)]))));
            };
            image.view().at(x, y) = Rgb8{channel(0), channel(1), channel(2)};
        }
    const StainEstimate a = estimate_stain_vectors(image.view(), hdab());
    const StainEstimate b = estimate_stain_vectors(image.view(), hdab());
    ASSERT_EQ(a.source, VectorSource::Estimated) << a.fallback_reason;
    EXPECT_EQ(a.matrix.rows(), b.matrix.rows());
    // 8-bit rounding moves the extremes a little, not more than two degrees here.
    EXPECT_LT(a.angles_degrees[0], 2.0);
    EXPECT_LT(a.angles_degrees[1], 2.0);
    // A sample of every other pixel of every other row when max_pixels asks for a quarter.
    StainEstimateOptions quarter;
    quarter.max_pixels = 300 * 200 / 4;
    EXPECT_NEAR(double(estimate_stain_vectors(image.view(), hdab(), quarter).tissue_pixels), a.tissue_pixels / 4.0,
                a.tissue_pixels * 0.02);
}

TEST(StainEstimation, FallsBackOnTooLittleTissue) {
    const RgbImage glass(100, 100, Rgb8{255, 255, 255});
    const StainEstimate e = estimate_stain_vectors(glass.view(), hdab());
    EXPECT_EQ(e.source, VectorSource::Preset);
    EXPECT_EQ(e.matrix.rows(), hdab().rows());
    EXPECT_NE(e.fallback_reason.find("too little tissue"), std::string::npos) << e.fallback_reason;
    EXPECT_EQ(e.angles_degrees, (std::array<double, 2>{0.0, 0.0}));
}

TEST(StainEstimation, FallsBackWhenOneStainIsAbsent) {
    const Vec3 h = rotated(hdab().rows()[0], hdab().rows()[1], 4.0);
    std::vector<Vec3> od = mixtures(h, h);
    const StainEstimate e = estimate_stain_vectors(od, hdab());
    EXPECT_EQ(e.source, VectorSource::Preset);
    EXPECT_NE(e.fallback_reason.find("one stain absent"), std::string::npos) << e.fallback_reason;
}

TEST(StainEstimation, FallsBackWhenAVectorIsFarFromThePreset) {
    const Vec3 h = hdab().rows()[0], d = hdab().rows()[1];
    // Turned towards red, out of the plane of the preset's two.
    const Vec3 red_h = rotated(h, {1, 0, 0}, 30.0);
    const StainEstimate e = estimate_stain_vectors(mixtures(red_h, d), hdab());
    EXPECT_EQ(e.source, VectorSource::Preset);
    EXPECT_NE(e.fallback_reason.find("hematoxylin vector lies 30.0 degrees"), std::string::npos) << e.fallback_reason;
    StainEstimateOptions loose;
    loose.max_angle_degrees = 35.0;
    EXPECT_EQ(estimate_stain_vectors(mixtures(red_h, d), hdab(), loose).source, VectorSource::Estimated);
}

TEST(StainEstimation, SaysWhenTheSlideLooksUnlikeTheStain) {
    // An H&E slide converted as H-DAB: the second stain found is eosin, 48 degrees from DAB.
    const StainMatrix he = preset_stain_matrix("H-E");
    const StainEstimate e = estimate_stain_vectors(mixtures(he.rows()[0], he.rows()[1]), hdab());
    EXPECT_EQ(e.source, VectorSource::Preset);
    EXPECT_NE(e.fallback_reason.find("dab vector lies"), std::string::npos) << e.fallback_reason;
    EXPECT_NE(e.fallback_reason.find("looks unlike this stain"), std::string::npos) << e.fallback_reason;
}

TEST(StainEstimation, FallsBackForThreeStains) {
    const StainMatrix hed = preset_stain_matrix("H-E-DAB");
    const StainEstimate e = estimate_stain_vectors(mixtures(hed.rows()[0], hed.rows()[2]), hed);
    EXPECT_EQ(e.source, VectorSource::Preset);
    EXPECT_NE(e.fallback_reason.find("3 vectors"), std::string::npos) << e.fallback_reason;
}

// Hematoxylin at 0.2..0.8 with the DAB channel's concentration drawn from a normal distribution of `sigma`
// around `centre`, through 8 bits.
RgbImage counterstained(double centre, double sigma) {
    const Vec3 h = hdab().rows()[0], d = hdab().rows()[1];
    std::mt19937 rng(11);
    std::normal_distribution<double> noise(centre, sigma);
    RgbImage image(400, 400);
    for (int y = 0; y < 400; ++y)
        for (int x = 0; x < 400; ++x) {
            const double ch = 0.2 + 0.6 * x / 399.0, cd = noise(rng);
            auto channel = [&](int k) {
                const double od = ch * h[std::size_t(k)] + cd * d[std::size_t(k)];
                return std::uint8_t(std::clamp(std::lround(255.0 * std::pow(10.0, -od)), 0L, 255L));
            };
            image.view().at(x, y) = Rgb8{channel(0), channel(1), channel(2)};
        }
    return image;
}

TEST(GateFloorEstimation, IsTheMedianPlusTwoLowerSigmas) {
    const GateFloorEstimate e = estimate_gate_floor(counterstained(0.01, 0.025).view(), hdab(), 1, 0.09, 0.17);
    ASSERT_TRUE(e.estimated) << e.fallback_reason;
    EXPECT_NEAR(e.median, 0.01, 0.006);
    EXPECT_NEAR(e.sigma, 0.025, 0.006);
    EXPECT_NEAR(e.floor, 0.06, 0.015);
    EXPECT_DOUBLE_EQ(e.floor, e.median + 2 * e.sigma);
    EXPECT_GT(e.pixels, 100000u);
}

TEST(GateFloorEstimation, IsClamped) {
    EXPECT_DOUBLE_EQ(estimate_gate_floor(counterstained(0.0, 0.002).view(), hdab(), 1, 0.09, 0.17).floor, 0.05);
    EXPECT_DOUBLE_EQ(estimate_gate_floor(counterstained(0.05, 0.06).view(), hdab(), 1, 0.09, 0.17).floor, 0.15);
    // and below od_background
    EXPECT_DOUBLE_EQ(estimate_gate_floor(counterstained(0.05, 0.06).view(), hdab(), 1, 0.09, 0.12).floor, 0.11);
}

TEST(GateFloorEstimation, FallsBackWithoutCounterstain) {
    const RgbImage glass(100, 100, Rgb8{255, 255, 255});
    const GateFloorEstimate e = estimate_gate_floor(glass.view(), hdab(), 1, 0.09, 0.17);
    EXPECT_FALSE(e.estimated);
    EXPECT_DOUBLE_EQ(e.floor, 0.09);
    EXPECT_NE(e.fallback_reason.find("too little counterstain"), std::string::npos) << e.fallback_reason;
}

}  // namespace
}  // namespace scalestain
