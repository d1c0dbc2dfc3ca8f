// Internal to dicom/ (includes DCMTK): the attributes of the scanner-side RGB instances of
// source_series_writer.hpp, everything except Pixel Data and, for TILED_SPARSE, the Per-Frame Functional
// Groups Sequence (plane_position_items.hpp, which the writer streams after it).
#pragma once

#include <memory>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>

#include "dicom/write/source_series_writer.hpp"

namespace scalestain {

// The dataset of level `level` holding `frames` frames. `spec` must be valid (SourceSeriesWriter checks
// it) and carry a content date-time. Throws Error(Internal) if DCMTK refuses a value. Thread-safe.
std::unique_ptr<DcmDataset> source_instance_dataset(const SourceSeriesSpec& spec, const SourceSeriesUids& uids,
                                                    int level, int frames);

// Photometric Interpretation of frames encoded by encode_source_frame with `codec`.
const char* source_photometric(FrameCodec codec) noexcept;

}  // namespace scalestain
