// What the daemon computes for each series (the [processing] table and its rules).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "service/convert/conversion_params.hpp"

namespace scalestain {

// A processing rule: every given `match_*` must match (globs compare case-insensitively); the first
// matching rule decides. The action is either skip, or a stain, channel and/or importance mapping replacing
// those of the defaults (processing.default_stain, ...).
struct ProcessingRule {
    std::string match_coded_stain;         // empty: any
    std::string match_series_description;  // glob; empty: any
    std::string match_study_description;   // glob; empty: any
    std::string match_calling_ae;          // empty: any
    bool skip = false;
    std::string stain;    // empty: the default stain
    std::string channel;  // empty: the default channel
    // The importance mapping for this rule's slides (a stain fainter or stronger than H-DAB's DAB); unset:
    // the default mapping.
    std::optional<double> od_background;
    std::optional<double> od_full;
    // The spatial gate for this rule's slides (pipeline/importance_gate.hpp); each unset field: the default's.
    std::optional<GateKind> gate;
    std::optional<int> gate_size;
    std::optional<double> gate_floor;
    // The slide's own estimates (processing.estimate_vectors / estimate_floor) for this rule's slides; unset:
    // the default's.
    std::optional<bool> estimate_vectors;
    std::optional<bool> estimate_floor;

    bool sets_gate() const { return gate || gate_size || gate_floor; }
    bool sets_estimates() const { return estimate_vectors || estimate_floor; }

    // A copy of `defaults` with what this (not skipping) rule sets in place of theirs.
    ConversionParams applied_to(const ConversionParams& defaults) const {
        ConversionParams p = defaults;
        if (!stain.empty()) p.stain = stain;
        if (!channel.empty()) p.channel = channel;
        p.range = {od_background.value_or(defaults.range.od_background), od_full.value_or(defaults.range.od_full)};
        p.gate = {gate.value_or(defaults.gate.kind), gate_size.value_or(defaults.gate.size),
                  gate_floor.value_or(defaults.gate.od_floor)};
        p.estimate_vectors = estimate_vectors.value_or(defaults.estimate_vectors);
        p.estimate_floor = estimate_floor.value_or(defaults.estimate_floor);
        return p;
    }

    bool operator==(const ProcessingRule&) const = default;
};

struct ProcessingConfig {
    // What every series gets unless a rule says otherwise: processing.default_stain, default_channel,
    // od_background, od_full, gate, gate_size, gate_floor, codec, jpeg_quality and omit_start_level.
    ConversionParams defaults;
    bool skip_he = true;  // H&E slides carry no target stain: do not convert them
    std::vector<ProcessingRule> rules;

    bool operator==(const ProcessingConfig&) const = default;
};

}  // namespace scalestain
