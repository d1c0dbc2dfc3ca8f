// Synthetic immunohistochemistry (hematoxylin + DAB) whole-slide image with exact ground truth: the
// reference input for checking the Scale Stain pyramid (every DAB object drawn is known, with its position,
// size and strength) and for load tests at any slide size.
//
// The slide is a pure function of its parameters: any rectangle is rendered from the seed alone through
// counter-based hashes of (seed, cell, index), so tiles can be rendered in any order, in any size, on any
// thread, and always assemble into the same pixels. Nothing is stored per cell, so a 50000 x 50000 slide
// object holds no more memory than a 1000 x 1000 one.
//
// Appearance (Beer-Lambert): each channel c is 255 * 10^-(cH * odH[c] + cD * odD[c]) plus a small uniform
// noise, rounded and clamped to 0..255, where cH and cD are the hematoxylin and DAB concentrations:
//   - glass outside tissue: concentrations 0 (white, noise only);
//   - tissue: large smooth blobs (thresholded low-frequency value noise) with a soft border, carrying a
//     faint hematoxylin counterstain and nuclei-like hematoxylin disks on a jittered grid;
//   - DAB objects: sparse ellipses placed in cells of kCellSize x kCellSize pixels, each cell holding a
//     Poisson-distributed number of candidates; a candidate is kept only if its centre lies in tissue.
// All concentrations are multiplied by the tissue weight (0 on glass, 1 inside tissue, a ramp across the
// border), so nothing is ever drawn on glass.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "pipeline/image.hpp"

namespace scalestain {

// An optical-density vector (R, G, B): the OD a unit concentration of a stain adds to each channel.
using OdVector = std::array<float, 3>;

struct SyntheticSlideParams {
    int width = 1024;   // pixels, 1 .. 2^24
    int height = 1024;  // pixels, 1 .. 2^24
    std::uint64_t seed = 1;

    // Expected number of DAB objects per 10^6 pixels of tissue (0 .. 5000). Candidates fall uniformly over
    // the whole slide at this rate and those outside tissue are dropped, so the count over a region is
    // Poisson with mean density * (tissue pixels in the region) / 10^6.
    double dab_objects_per_megapixel = 30.0;
    // Semi-major axis of DAB objects in pixels, uniform in [min, max]; 1 <= min <= max <= 64. Each object
    // is an ellipse with axis ratio uniform in [1, 1.6] and a uniformly random orientation.
    float dab_min_radius = 3.0f;
    float dab_max_radius = 15.0f;
    // Peak DAB concentration of an object, uniform in [min, max]; 0 < min <= max <= 3.
    float dab_min_strength = 0.1f;
    float dab_max_strength = 1.2f;

    // Expected fraction of the slide's area that is tissue (0 .. 1); 1 makes the whole slide tissue, 0
    // makes it all glass. The soft border around tissue adds a little partly stained area.
    double tissue_fraction = 0.6;
    // Size in pixels of the coarse structure of the tissue blobs (16 .. 2^20).
    int tissue_scale = 1024;
    // Hematoxylin concentration of the counterstain inside tissue (0 .. 2).
    float counterstain = 0.12f;
    // Half-width, in 8-bit intensity levels, of the uniform noise added to every channel (0 .. 32).
    float noise_amplitude = 2.0f;

    // Stain OD vectors, Ruifrok & Johnston's H-DAB values by default. Each is normalised to unit length,
    // so a concentration equals the OD along the stain's direction. Components must be >= 0, not all 0.
    OdVector hematoxylin_od{0.650f, 0.704f, 0.286f};
    OdVector dab_od{0.268f, 0.570f, 0.776f};
};

// One DAB object of the ground truth. Its DAB concentration at pixel (px, py) is
// peak_concentration * min(1, (1 - rho) / 0.35) for rho < 1 and 0 outside, where rho is the elliptic
// distance of (px - x, py - y) (radius along `angle`, minor_radius across it), times the tissue weight
// (which is 1 at the centre). Overlapping objects add up.
struct DabObject {
    std::uint64_t id;          // unique over the slide; increases in the enumeration order of for_each_object
    int x, y;                  // centre pixel, always inside the slide and inside tissue
    float radius;              // semi-major axis, pixels; the object covers no pixel farther than this
    float minor_radius;        // semi-minor axis, pixels
    float angle;               // orientation of the major axis, radians from +x towards +y, in [0, pi)
    float peak_concentration;  // DAB concentration (= OD along the unit DAB vector) at the centre
    friend bool operator==(const DabObject&, const DabObject&) = default;
};

struct StainConcentrations {
    float hematoxylin;
    float dab;
};

enum class ObjectSelection {
    Overlapping,   // objects whose disc of `radius` about the centre reaches a pixel of the rectangle
    CentreInside,  // objects whose centre pixel lies in the rectangle (tiles partition the objects)
};

// Immutable after construction; every member function is const and thread-safe.
class SyntheticSlide {
public:
    static constexpr int kCellSize = 256;  // side of the cells DAB objects are placed in

    // Throws Error(InvalidArgument) naming the first parameter out of its documented range.
    explicit SyntheticSlide(const SyntheticSlideParams& params);

    // The parameters as given, except that the OD vectors are normalised to unit length.
    const SyntheticSlideParams& params() const { return params_; }
    int width() const { return params_.width; }
    int height() const { return params_.height; }

    // Renders the rectangle [x, x + out.width()) x [y, y + out.height()) of the slide into `out`. The
    // rectangle may extend past the slide (edge tiles): pixels outside the slide are pure white
    // (255, 255, 255). Pixels depend only on the parameters and the pixel position. Memory used is
    // proportional to the rectangle (at most a few MB per call), never to the slide.
    void render(int x, int y, RgbView out) const;

    // The stain concentrations render() turns into pixel (x, y), before noise and 8-bit rounding.
    // Throws Error(InvalidArgument) if (x, y) is outside the slide.
    StainConcentrations concentrations_at(int x, int y) const;

    // True where the tissue weight is 1 (DAB objects are placed only there). Throws Error(InvalidArgument)
    // if (x, y) is outside the slide.
    bool in_tissue(int x, int y) const;

    // The DAB objects for the rectangle [x, x + w) x [y, y + h) (clipped to the slide), in enumeration
    // order. Throws Error(InvalidArgument) if w or h is negative.
    std::vector<DabObject> objects_in(int x, int y, int w, int h,
                                      ObjectSelection selection = ObjectSelection::Overlapping) const;

    int cell_columns() const { return cell_columns_; }
    int cell_rows() const { return cell_rows_; }

    // Calls visit for every DAB object whose centre lies in cell rows [first_row, end_row), cell by cell in
    // row-major order, without holding more than one object at a time: for streaming the ground truth of
    // any slide size. Throws Error(InvalidArgument) if the range is not within [0, cell_rows()]; exceptions
    // thrown by visit propagate.
    void for_each_object(int first_row, int end_row, const std::function<void(const DabObject&)>& visit) const;
    void for_each_object(const std::function<void(const DabObject&)>& visit) const {
        for_each_object(0, cell_rows_, visit);
    }

private:
    struct TissueOctave {
        int scale;
        float weight;
        std::uint64_t key;
    };
    struct Scratch;

    float tissue_noise_at(int x, int y) const;
    float tissue_weight_from_noise(float noise) const;
    template <typename Visit>
    void visit_cell(int cx, int cy, Visit&& visit) const;
    // Fills hem and dab (row-major, stride w) with the final concentrations of [x, x+w) x [y, y+h), a
    // rectangle inside the slide.
    void rasterise(int x, int y, int w, int h, Scratch& scratch) const;

    SyntheticSlideParams params_;
    int cell_columns_ = 0;
    int cell_rows_ = 0;
    double candidates_per_cell_ = 0.0;
    float tissue_low_ = 0.0f;  // noise value at which the tissue weight starts rising from 0
    std::array<TissueOctave, 2> octaves_{};
    std::uint64_t nucleus_key_ = 0;
    std::uint64_t dab_key_ = 0;
    std::uint64_t noise_key_ = 0;
};

}  // namespace scalestain
