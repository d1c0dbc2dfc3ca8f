// Stain matrix of colour deconvolution (Ruifrok & Johnston 2001): one optical-density (OD) vector per
// stain, as rows of a 3x3 matrix M, so that the OD of a pixel is od = c * M for the row vector c of stain
// concentrations, and c = od * M^-1. Each stain's concentration is therefore the dot product of the
// pixel's OD with one column of the inverse, which is all a deconvolver needs.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/image.hpp"

namespace scalestain {

using Vec3 = std::array<double, 3>;
using Mat3 = std::array<Vec3, 3>;  // row-major: m[row][column]

// One stain: its channel name and its OD vector (R, G, B absorbance; any positive scale, it is normalised).
struct StainVector {
    std::string name;
    Vec3 od;
};

// How a missing third vector is completed when only two stains are given.
enum class ThirdVector {
    // The ImageJ Colour Deconvolution plugin (Landini), the source of most published vectors: component k
    // is sqrt(1 - a_k^2 - b_k^2) where that is positive, else 0, then the vector is normalised. Its
    // concentrations match the plugin's, but the completed vector is not orthogonal to the given ones and
    // takes part of a faint stain's OD: weakly DAB-positive Ki-67 nuclei came out at about half the DAB OD
    // scikit-image finds (0.074 against 0.13 OD, median), below any floor that keeps the haze out.
    SquaresComplement,
    // scikit-image (colorconv.py, e.g. hdx_from_rgb): the cross product a x b. The two given stains'
    // columns of the inverse then lie in their own plane, so OD off that plane (noise, a third dye) does not
    // leak into them and a faint stain keeps its OD. The default (kDefaultThirdVector).
    CrossProduct,
};

// The completion every preset and custom two-stain spec gets unless told otherwise.
inline constexpr ThirdVector kDefaultThirdVector = ThirdVector::CrossProduct;

// Name given to a completed third channel.
inline constexpr std::string_view kResidualChannel = "residual";

// OD magnitude whose transmitted colour is a stain's display colour: display = 255 * 10^(-k * od_unit)
// per component, with od_unit the normalised vector. k = 1 keeps every published stain recognisable
// (DAB (138,69,43) brown, hematoxylin (57,50,132) blue-violet) without going black.
inline constexpr double kDisplayOd = 1.0;

// Stain and channel names compare ASCII case-insensitively ("DAB" == "dab").
bool stain_name_equals(std::string_view a, std::string_view b) noexcept;

// Immutable after construction; all const members are safe to call concurrently.
class StainMatrix {
public:
    // Takes 2 or 3 stains. Rows are normalised to unit length; with 2 stains the third row is completed by
    // `completion` and named kResidualChannel. The inverse is computed once here.
    // Throws Error(InvalidArgument) when the count is not 2 or 3, a name is empty, contains ':', ';' or ','
    // or repeats another (ignoring case), a component is negative or not finite, a vector is zero, or the
    // matrix is singular (vectors linearly dependent, or a completion that degenerates).
    explicit StainMatrix(std::vector<StainVector> stains, ThirdVector completion = kDefaultThirdVector);

    // Number of stains given (2 or 3); the matrix itself is always 3x3.
    int given_count() const noexcept { return given_count_; }

    // Normalised rows (the third one completed if needed) and their inverse.
    const Mat3& rows() const noexcept { return rows_; }
    const Mat3& inverse() const noexcept { return inverse_; }

    // The column of the inverse giving `channel`'s concentration from an OD row vector. channel in [0, 3).
    Vec3 inverse_column(std::size_t channel) const noexcept;

    // Channel names, in row order; always 3 (the third may be kResidualChannel).
    const std::array<std::string, 3>& channel_names() const noexcept { return names_; }

    // Index of the channel named `name` (case-insensitive). Throws Error(NotFound) naming the channels.
    std::size_t channel_index(std::string_view name) const;

    // The colour a unit concentration of `channel` transmits: 255 * 10^(-kDisplayOd * row), rounded.
    Rgb8 display_colour(std::size_t channel) const noexcept;

private:
    Mat3 rows_{};
    Mat3 inverse_{};
    std::array<std::string, 3> names_;
    int given_count_ = 0;
};

// Parses "name:r,g,b;name:r,g,b[;name:r,g,b]" (spaces around tokens allowed) into a StainMatrix with the
// given completion. Throws Error(InvalidArgument) naming the malformed part, or any error of StainMatrix.
StainMatrix parse_stain_matrix(std::string_view text, ThirdVector completion = kDefaultThirdVector);

}  // namespace scalestain
