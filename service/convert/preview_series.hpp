// The blended preview of one Scale Stain pyramid, for viewers that cannot overlay two series: a VL Whole
// Slide Microscopy RGB JPEG series whose every level is the source, mean-subsampled, with the importance
// map of that level (max-subsampled) in the stain's display colour alpha-blended over it (pipeline/blend.hpp).
//
// Zoom fade: the interactive viewer of the paper (4.2) fades the blend out as the user zooms in. A static
// series cannot know the zoom, but each of its levels is one, so level L (downsample d_L from the start
// level, overview downsample d_N) is blended with factor  blend * zoom_fade(d_L, 1, d_N):  the start level
// shows the original only, the overview the full blend, the levels between a blend linear in the level
// index. The factor and the fade of each level are stated in its Derivation Description.
//
// It runs beside the conversion of its pyramid: the start level's RGB strips that feed the Scale Stain
// PyramidBuilder also feed an RgbPyramidBuilder (mean), both cascades emit the same (level, column, row)
// tiles in the same order, and each importance tile waits only until the RGB tile of its place arrives,
// so memory holds the two cascades' strips and the tiles of one strip, never a level.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dicom/write/derived_series_writer.hpp"
#include "dicom/write/source_series_writer.hpp"
#include "pipeline/image.hpp"
#include "pipeline/pyramid_builder.hpp"
#include "pipeline/base/thread_pool.hpp"

namespace scalestain {

struct PreviewOptions {
    std::string sensitivity_label;  // the pyramid to preview: "10x", or "level 2" (ConvertedPyramid's label)
    // Blending factor at the overview, in [0, 1]. 0.75: the map at full strength over the original faded
    // halfway to white, so that stained objects stand out most from the tissue around them while the
    // tissue stays visible (on a synthetic H-DAB slide, object/background colour distance 236 against 231
    // at 0.5, the background changed by 22 of 255 against 43 at 1).
    double blend = 0.75;
    int jpeg_quality = 90;  // 1..100
};

struct ConvertedPreview {
    std::string series_instance_uid;
    std::vector<SourceInstance> instances;  // one per level, level by level
    std::uint64_t tiles = 0;
    std::uint64_t bytes = 0;  // sizes of the written files
};

// Checks that `labels` (the sensitivity labels a series yields) contain options.sensitivity_label and that
// blend and quality are in range. Throws Error(NotFound) "... available: 10x, 5x" naming every label, or
// Error(InvalidArgument) naming the bad value. Pure.
void check_preview_options(const PreviewOptions& options, const std::vector<std::string>& labels);

// Not thread-safe: one feeding thread (the converter's).
class PreviewSeries {
public:
    // `pyramid` is the spec of the Scale Stain series being written (levels, tiles, geometry, sources,
    // stain); `colour` the stain's display colour (Deconvolver::colour()). The series is written into
    // `output_directory` (created if needed). UIDs derive from the pyramid's UIDs, the blend and the quality:
    // the same conversion gives the same preview. The pool must outlive this object and be idle during
    // feed(). Throws Error(InvalidArgument) for options out of range, Error(Io) when the folder cannot be
    // created, and what SourceSeriesWriter's constructor throws.
    PreviewSeries(const DerivedSeriesSpec& pyramid, const PreviewOptions& options, Rgb8 colour,
                  const std::string& output_directory, ThreadPool& pool);
    ~PreviewSeries();
    PreviewSeries(const PreviewSeries&) = delete;
    PreviewSeries& operator=(const PreviewSeries&) = delete;

    // The sink to give the Scale Stain PyramidBuilder: passes every importance tile on to `next` unchanged
    // and keeps a copy for the blend. `next` must outlive this object.
    TileSink& tee(TileSink& next);
    // Feeds the start-level strip that was just fed to the PyramidBuilder (the same pixels): blends, encodes
    // (JPEG, on the pool) and writes every preview tile it completes. Throws Error(Internal) when the two
    // cascades disagree (a strip not fed to both), and what writing throws (Io, ResourceExhausted).
    void feed(ConstRgbView strip);
    // Completes the series and syncs its files to disk. Throws Error(InvalidArgument) when levels are
    // incomplete (not every strip was fed), Error(Io) when syncing fails.
    ConvertedPreview finish();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace scalestain
