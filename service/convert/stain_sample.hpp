// The sample of a slide that its stain vectors and gate floor are estimated from (pipeline/
// stain_estimation.hpp), read before a conversion starts: colours do not depend on the level, and a low
// level holds the whole tissue in few pixels.
#pragma once

#include <functional>
#include <string>

#include "dicom/core/stain_metadata.hpp"
#include "dicom/core/wsi_level.hpp"
#include "pipeline/image.hpp"
#include "pipeline/stain_estimation.hpp"
#include "service/convert/conversion_params.hpp"

namespace scalestain {

// The level sampled: the smallest with at least kStainSamplePixels pixels, else the largest (a slide smaller
// than that is sampled whole).
inline constexpr std::size_t kStainSamplePixels = std::size_t(1) << 18;
int stain_sample_level(const WsiSeries& series);

// The pixels of that level, whole when it has at most 4 * kStainSamplePixels; otherwise a mosaic of the
// tiles of an evenly spaced grid of at most 8 x 8 tiles, each keeping every k-th pixel of every k-th row
// so that the mosaic holds at most 4 * kStainSamplePixels. Deterministic; absent tiles and broken frames
// read as glass (which the estimate leaves out).
RgbImage read_stain_sample(const WsiSeries& series);

// estimate_slide_stain on read_stain_sample when params ask for an estimate (estimate_vectors, or
// estimate_floor with the median gate), each estimate's note passed to `note`; params' own matrix and gate
// otherwise, with nothing read.
SlideStain slide_stain(const WsiSeries& series, const ConversionParams& params,
                       const std::function<void(const std::string&)>& note);

// Where the vectors and the floor of `metadata` came from, when params asked for an estimate (the metadata of
// a conversion without one stays as it was, byte for byte).
void record_estimates(StainMetadata& metadata, const SlideStain& slide, const ConversionParams& params);

}  // namespace scalestain
