// A synthetic IHC slide (service/synth/synthetic_slide.hpp) written the way a scanner would deliver it: a DICOM
// VL Whole Slide Microscopy series with a mean-subsampled pyramid (dicom/write/source_series_writer.hpp), the
// ground truth of every DAB object as JSON, and optionally a tiled JPEG TIFF of the same pyramid.
//
// Streaming: strips of one tile row are rendered in parallel on the pool and cascaded through an
// RgbPyramidBuilder; finished tiles are encoded in parallel a tile row at a time and written as they come.
// Memory is a few strips per level, whatever the slide's height; the ground truth is written object by
// object.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "dicom/write/frame_encoder.hpp"
#include "dicom/write/source_series_writer.hpp"
#include "service/synth/synthetic_slide.hpp"
#include "pipeline/base/thread_pool.hpp"

namespace scalestain {

struct SyntheticSeriesOptions {
    std::string output_directory;  // created if missing
    SyntheticSlideParams slide;
    int tile = 256;  // square tiles, even, 16..4096
    FrameCodec codec = FrameCodec::JpegBaseline;
    int jpeg_quality = 90;
    // TILED_SPARSE, leaving out tiles that are entirely glass: pixel for pixel what the same slide renders
    // with no tissue at all. A level keeps at least one tile.
    bool sparse = false;
    int levels = 0;     // 0: down to the first level that fits in one tile
    bool tiff = false;  // also write slide.tif (tiles must then be a multiple of 16)
    // A real tissue image (PNG, JPEG or TIFF as pipeline/codecs/image_codec.hpp decodes) tiled over the base level
    // instead of the synthetic tissue, mirrored at its edges so that no seam shows: a slide of any size that
    // compresses like a real scan (0.5-1 byte per pixel in JPEG), for benchmarks. Requires no DAB objects
    // (slide.dab_objects_per_megapixel 0: the image's own stain is the content) and TILED_FULL.
    std::string texture_path;
    double pixel_spacing_mm = 0.00025;  // base level (40x)
    std::string software_version = "unknown";
    std::string content_datetime;  // "YYYYMMDDHHMMSS"; empty: now
};

struct SyntheticSeriesResult {
    std::vector<SourceInstance> instances;  // level by level
    std::string ground_truth_path;
    std::string tiff_path;  // empty without --tiff
    std::uint64_t dab_objects = 0;
    std::uint64_t tiles_written = 0;  // DICOM frames over all levels
    std::uint64_t tiles_omitted = 0;  // glass tiles left out (sparse)
};

// Writes the series, DIR/ground_truth.json and, when asked, DIR/slide.tif. Throws Error(InvalidArgument)
// for bad options or slide parameters, Error(Io) / Error(ResourceExhausted) when writing fails. Uses the
// pool for rendering, subsampling and encoding; not to be called twice at once on the same pool.
SyntheticSeriesResult write_synthetic_series(const SyntheticSeriesOptions& options, ThreadPool& pool);

// The text the series' UIDs are derived from: everything that determines its pixels and layout.
std::string synthetic_series_identity(const SyntheticSeriesOptions& options);

}  // namespace scalestain
