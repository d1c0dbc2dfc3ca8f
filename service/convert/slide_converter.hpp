// Converts one VL WSI series into its Scale Stain series: for every start level the sensitivity plan
// allows, the level's tiles are decoded once, deconvolved, streamed through the PyramidBuilder and written
// as a derived series. Memory holds a strip of tiles per level, never a level. Used by `scalestain
// convert` and by the daemon's workers.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "service/convert/conversion_params.hpp"
#include "service/convert/preview_series.hpp"
#include "dicom/core/wsi_level.hpp"
#include "dicom/write/derived_series_writer.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

struct ConversionProgress {
    int pyramid = 0;                // 0-based index of the pyramid being computed
    int pyramids = 0;               // how many the series yields
    std::uint64_t strips_done = 0;  // start-level strips done, over all pyramids
    std::uint64_t strips_total = 0;
};

// How and where a conversion runs; what it computes is its ConversionParams.
struct ConversionOptions {
    unsigned threads = 0;          // 0: one per core
    std::string output_directory;  // each pyramid goes into a folder "sensitivity-<label>" inside it
    std::string content_datetime;  // "YYYYMMDDHHMMSS"; empty: now (tests fix it for byte-identical output)
    // Also write the blended RGB preview (preview_series.hpp) of the pyramid with this sensitivity label,
    // into a folder "preview-<label>" next to the pyramid's.
    std::optional<PreviewOptions> preview;
    // Called after every strip from the converting thread.
    std::function<void(const ConversionProgress&)> on_progress;
    // Called with each lenient-reading note and broken-frame message; may be called from worker threads,
    // never concurrently.
    std::function<void(const std::string&)> on_note;
    // When set, read before every strip: once true, convert_series throws ConversionCancelled. The files
    // written so far stay in output_directory for the caller to discard.
    const std::atomic<bool>* cancel = nullptr;
};

// What convert_series throws when options.cancel asks it to stop. ResourceExhausted, because the
// conversion was withdrawn its worker: the same input converts fine later.
class ConversionCancelled final : public Error {
public:
    ConversionCancelled() : Error(ErrorCode::ResourceExhausted, "conversion cancelled") {}
};

// The maps of one pyramid in another carrier than the WSI series (ConversionParams::parametric_map).
struct ConvertedCarrier {
    std::string series_instance_uid;
    std::vector<WrittenInstance> instances;
};

struct ConvertedPyramid {
    int start_level = 0;            // index into the series' levels
    std::string sensitivity_label;  // "10x", or "level 2" when the spacing is unknown
    std::string series_instance_uid;
    std::vector<WrittenInstance> instances;
    std::optional<ConvertedPreview> preview;  // when ConversionOptions::preview chose this pyramid
    // The same levels as a Parametric Map, in "parametric-map-<label>" beside the pyramid's folder, when
    // ConversionParams::parametric_map asks for it.
    std::optional<ConvertedCarrier> parametric_map;
};

struct ConversionResult {
    std::vector<ConvertedPyramid> pyramids;
    std::uint64_t tiles_written = 0;
    std::uint64_t bytes_written = 0;  // sizes of every file written: derived series, carriers and preview
    std::uint64_t source_bytes = 0;   // sizes of the series' files
    std::uint64_t base_pixels = 0;    // pixels of the base level (for base-level megapixels per second)
    std::uint64_t pixels_deconvolved = 0;
    int broken_frames = 0;
    double seconds = 0.0;
};

// The sensitivity label of a magnification: "40x", "2.5x", "0.625x".
std::string sensitivity_label(double nominal_magnification);

// Converts `series` (its VOLUME levels) into the derived series `params` describe, under
// options.output_directory; every written
// file is flushed to disk before this returns. Throws Error: InvalidArgument/NotFound for bad stain options,
// Unsupported when the series has no level to start from, and whatever reading or writing throws (Io,
// ResourceExhausted); ConversionCancelled once options.cancel is set. Broken frames do not throw: they
// are reported through on_note and read as background; but a start level whose every frame is broken (or
// that has none) throws Error(CorruptData) "level N (W x H): all F frames are broken, nothing to convert".
// A preview whose label the series does not yield throws Error(InvalidArgument) listing the labels, before
// any work (check_preview).
ConversionResult convert_series(const WsiSeries& series, const ConversionParams& params,
                                const ConversionOptions& options);

// The sensitivity labels of the pyramids `series` yields, largest start level first: "10x", or "level 2"
// when the level's spacing is unknown. Throws Error(Unsupported) as convert_series does for a series with
// nothing to convert.
std::vector<std::string> sensitivity_labels(const WsiSeries& series);
// The source levels those pyramids start from (indices into series.levels), in the same order: the levels
// a conversion decodes. Throws as sensitivity_labels does.
std::vector<int> start_source_levels(const WsiSeries& series);

// Where the pyramid of `series` visibly lacks levels: for each pair of neighbouring VOLUME levels (largest
// first) whose step (the larger's size over the smaller's, in columns or rows, the larger ratio) is more
// than 1.5 times the pyramid's smallest step, a text "4096x4096 -> 1024x1024". Empty for a pyramid of
// uniform steps (2x, or 4x as in slides converted from SVS) and for one or two levels, where nothing shows
// a level is missing. A scanner whose levels arrive one by one leaves such gaps for a while; a conversion
// then gives pyramids that a rerun replaces. Pure.
std::vector<std::string> pyramid_gaps(const WsiSeries& series);

// Checks, without writing anything, that `preview` names a pyramid of `series`, by its label ("10x") or
// by its start level ("level 0", whatever its label), and that its blend and quality are in range. Throws
// Error(InvalidArgument) naming the labels the series yields, Error(Unsupported) as sensitivity_labels.
void check_preview(const WsiSeries& series, const PreviewOptions& preview);

}  // namespace scalestain
