// Stain vectors and the median gate's floor estimated from a sample of one slide, so that the same tissue
// gives the same map whatever scanner and lab produced its colours. Pure pixels: the caller picks the sample
// (service/convert/stain_sample.hpp reads one from a low level of the slide before a conversion).
//
// Vectors: Macenko et al. 2009 ("A method for normalizing histology slides for quantitative analysis",
// ISBI 2009, 1107-1110). The optical densities of the tissue pixels (OD above od_threshold in each of
// R, G and B: glass and the faintest pixels carry mostly noise in their direction) span, to first order,
// the plane of the two stains. Its basis are the two eigenvectors of their covariance with the largest
// eigenvalues; each pixel's direction in that plane is an angle, and the robust extremes of the angles (the
// percentile-th and (100 - percentile)-th percentiles) are the two pure stains. They are given the preset's
// order (the assignment with the smaller sum of angles to the preset's vectors: hematoxylin first for
// H-DAB), and the third vector is their cross product, as the presets' (kDefaultThirdVector).
//
// Guards, each falling back to the preset's matrix with a reason: a preset of three stains (the plane holds
// two), too few tissue pixels, an angle spread too small (one stain absent: the extremes are noise), an
// estimated vector farther than max_angle_degrees from the preset's (another stain than the rule says, or a
// sample of something else).
//
// Floor: the median gate keeps a pixel whose neighbourhood's median concentration reaches the floor; below
// it lies the counterstain's noise in the target channel (JPEG chroma errors, the counterstain's colour
// differing from its vector). That noise is measured where the counterstain dominates: pixels with a
// counterstain concentration of at least counterstain_od and a target concentration below
// dominance * that. Faint target stain in those pixels makes the upper tail heavier, so the spread is taken
// from the lower half: sigma = P50 - P15.87 (one standard deviation of a normal distribution), and
// floor = P50 + k * sigma, clamped to [min_floor, max_floor].
//
// Everything is deterministic: pixels are visited on a fixed grid (every stride-th pixel of every stride-th
// row, stride the least that leaves at most max_pixels), percentiles are order statistics.
#pragma once

#include <array>
#include <cstddef>
#include <span>
#include <string>
#include <string_view>

#include "pipeline/deconvolver.hpp"
#include "pipeline/image.hpp"
#include "pipeline/importance_gate.hpp"
#include "pipeline/stain_matrix.hpp"

namespace scalestain {

enum class VectorSource {
    Preset,     // the preset's (or the custom spec's) vectors: estimation was not asked for, or fell back
    Estimated,  // estimated from the slide
};

// "preset" / "estimated".
std::string_view vector_source_name(VectorSource source) noexcept;

struct StainEstimateOptions {
    // A pixel is tissue when its OD exceeds this in each of R, G and B (Macenko's beta). A threshold on the
    // sum kept pale pixels whose direction JPEG noise turns: on the forward-model images of
    // tests/scripts/test_stain_estimation.py the hematoxylin estimate overshot by 4-9 degrees, 1.4-1.6 here.
    double od_threshold = 0.15;
    double percentile = 1.0;        // robust extremes: the 1st and 99th percentiles of the angles
    std::size_t min_pixels = 2000;  // fewer tissue pixels: too little tissue
    // Angle between the two extremes below which one stain is taken to be absent. The H-DAB preset's two
    // vectors are 37 degrees apart; the real scans in tests/data spread over 34-36.
    double min_spread_degrees = 10.0;
    double max_angle_degrees = 25.0;    // farther from the preset's vector: not this stain
    std::size_t max_pixels = 1u << 20;  // pixels visited, at most
};

struct StainEstimate {
    StainMatrix matrix;  // the estimated vectors, or the preset's on fallback
    VectorSource source = VectorSource::Preset;
    // Angle in degrees between each of the two given stains' vectors in `matrix` and the preset's (0, 0 on
    // fallback).
    std::array<double, 2> angles_degrees{};
    double spread_degrees = 0.0;  // between the robust extremes (0 when not reached)
    std::size_t tissue_pixels = 0;
    std::string fallback_reason;  // why the preset is used; empty when estimated
};

// Macenko's estimate of `preset`'s two stains on `sample`. Never throws for what the pixels hold (the
// guards fall back); throws Error(InvalidArgument) for options out of range.
StainEstimate estimate_stain_vectors(ConstRgbView sample, const StainMatrix& preset,
                                     const StainEstimateOptions& options = {});
// The same on optical densities (one R, G, B row per pixel), all of them (max_pixels does not apply).
StainEstimate estimate_stain_vectors(std::span<const Vec3> od, const StainMatrix& preset,
                                     const StainEstimateOptions& options = {});

struct GateFloorOptions {
    double counterstain_od = 0.15;  // counterstain concentration of a pixel counted
    double dominance = 0.5;         // the target's concentration below this times the counterstain's
    // Sigmas above the median. 3 put the floor at 0.15 on the low level of the Ki-67 scan and lost a quarter
    // of its faint nuclei; 2 meets the targets on every input of tests/scripts/test_stain_estimation.py.
    double k = 2.0;
    double min_floor = 0.05;
    double max_floor = 0.15;       // and below the caller's od_background
    std::size_t min_pixels = 500;  // fewer counted pixels: no estimate
    std::size_t max_pixels = 1u << 20;
};

struct GateFloorEstimate {
    double floor = 0.0;  // the estimate, or the fallback given
    bool estimated = false;
    std::size_t pixels = 0;  // counterstain-dominated pixels counted
    double median = 0.0;     // of the target's concentration in them
    double sigma = 0.0;      // P50 - P15.87
    std::string fallback_reason;
};

// The floor of the target channel `target` of `matrix` on `sample`; the counterstain is the first other
// given stain. Falls back to `fallback` (with a reason) when too few pixels are counted; the estimate is
// clamped to [min_floor, min(max_floor, od_background - 0.01)]. Throws Error(InvalidArgument) for a target
// that is not a given stain, or a matrix with one given stain.
GateFloorEstimate estimate_gate_floor(ConstRgbView sample, const StainMatrix& matrix, std::size_t target,
                                      double fallback, double od_background, const GateFloorOptions& options = {});

}  // namespace scalestain

namespace scalestain {

// What a map is computed with once the slide's own estimates are taken where asked: the vectors and the
// median gate's floor, each with where it came from and, for a fallback, why.
struct SlideStain {
    StainMatrix matrix;
    ImportanceGate gate;  // the floor estimated, or as given
    VectorSource vector_source = VectorSource::Preset;
    std::array<double, 2> angles_degrees{};  // of the two given stains' vectors to the preset's
    bool floor_estimated = false;
    std::string vector_note;  // a fallback's reason, or what was estimated; empty when not asked
    std::string floor_note;
};

// The vectors of `preset` estimated on `sample` when estimate_vectors (estimate_stain_vectors), then the floor
// of `gate` from the target channel `channel` of the vectors used when estimate_floor and the gate is the
// median gate (estimate_gate_floor, below range.od_background). Never throws for what the sample holds.
SlideStain estimate_slide_stain(ConstRgbView sample, const StainMatrix& preset, std::size_t channel,
                                const ImportanceGate& gate, const ImportanceRange& range, bool estimate_vectors,
                                bool estimate_floor);

}  // namespace scalestain
