// What the daemon computes for each series (the [processing] table and its rules).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "convert/slide_converter.hpp"
#include "dicom/write/frame_encoder.hpp"
#include "pipeline/deconvolver.hpp"

namespace scalestain {

// A processing rule: every given `match_*` must match (globs compare case-insensitively); the first
// matching rule decides. The action is either skip, or a stain, channel and/or importance mapping replacing
// the defaults.
struct ProcessingRule {
    std::string match_coded_stain;         // empty: any
    std::string match_series_description;  // glob; empty: any
    std::string match_study_description;   // glob; empty: any
    std::string match_calling_ae;          // empty: any
    bool skip = false;
    std::string stain;    // empty: processing.default_stain
    std::string channel;  // empty: processing.default_channel
    // The importance mapping for this rule's slides (a stain fainter or stronger than H-DAB's DAB); unset:
    // processing.od_background / od_full.
    std::optional<double> od_background;
    std::optional<double> od_full;

    bool operator==(const ProcessingRule&) const = default;
};

struct ProcessingConfig {
    std::string default_stain = "H-DAB";  // preset name or custom vectors (stain_matrix_from_spec)
    std::string default_channel = "dab";
    FrameCodec codec = ConversionOptions{}.codec;  // the fastest lossless codec: see dicom/write/frame_encoder.hpp
    int jpeg_quality = 90;                         // for codec "jpeg" only
    bool skip_he = true;                           // H&E slides carry no target stain: do not convert them
    bool omit_start_level = ConversionOptions{}.omit_start_level;  // derived series without their start level
    ImportanceRange range{};  // od_background, od_full: the mapping of concentrations to 8 bits
    std::vector<ProcessingRule> rules;

    bool operator==(const ProcessingConfig&) const = default;
};

}  // namespace scalestain
