// Internal to dicom/ (includes DCMTK): the life of one instance file the series writers produce. The header
// (meta information and every attribute before Pixel Data) is written by DCMTK to "<final path>.part", the
// frames are appended as raw bytes (pixel_data_stream.hpp), and once they are all there the lossy
// compression ratio placeholder is filled in and the file renamed to its final path, so a file under its
// final name is always complete. Functions are thread-safe for distinct files.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>

#include "dicom/write/frame_encoder.hpp"

namespace scalestain {

// Writes `dataset` as a Part 10 file at `path` in the transfer syntax of `codec` (explicit lengths, no
// group lengths) and returns the file's size. A syntax DCMTK does not know (HTJ2K) is written as JPEG 2000
// Lossless, which encodes a header alike, and the meta information's UID then replaced. Throws Error(Io)
// naming the file when DCMTK cannot write it, Error(Internal) when the meta information cannot be patched.
std::size_t write_instance_header(std::unique_ptr<DcmDataset> dataset, const std::string& path, FrameCodec codec);

// Overwrites the kRatioPlaceholder (wsi_dataset_common.hpp) in the file at `path`, within its first
// `header_bytes` bytes, with `ratio`. Throws Error(Internal) when the placeholder is not found, Error(Io)
// when the file cannot be rewritten.
void patch_compression_ratio(const std::string& path, std::size_t header_bytes, double ratio);

// Completes the instance at `part_path` whose frames are all written: with a lossy `codec` its compression
// ratio becomes `raw_bytes` (the frames uncompressed) over `stored_bytes` (as encoded); then the file is
// renamed to `final_path`. Throws as patch_compression_ratio, and Error(Io) when the rename fails.
void publish_instance(const std::string& part_path, const std::string& final_path, std::size_t header_bytes,
                      FrameCodec codec, double raw_bytes, std::uint64_t stored_bytes);

}  // namespace scalestain
