// The --stain / --channel / --od-background / --od-full / --gate* options that every command computing an
// importance map shares, turned into a Deconvolver and a gate.
#pragma once

#include <string>

#include "pipeline/deconvolver.hpp"
#include "pipeline/importance_gate.hpp"
#include "service/cli/command_line.hpp"

namespace scalestain::cli {

// Option names to add to a command's OptionSpec.
void add_stain_options(OptionSpec& spec);

// Help text lines describing those options, with the defaults of ImportanceRange and ImportanceGate.
std::string stain_options_help();

// What the options ask for, checked.
struct StainMapping {
    Deconvolver deconvolver;  // maps with gated_range(gate, range)
    ImportanceRange range;    // as given: od_background is the cut-off without a gate, the strong level with one
    ImportanceGate gate;
    GateLevels levels;
    bool estimate_vectors = false;  // --estimate-vectors
    bool estimate_floor = false;    // --gate-floor auto

    // The gated importance map of a whole image (what a conversion's start level holds).
    GrayImage map(ConstRgbView in) const { return apply_gate(deconvolver.run(in).view(), levels); }
};

// Builds the mapping the options ask for (--stain and --channel are required). Throws Error (NotFound for
// an unknown preset or channel, InvalidArgument for bad vectors, ranges or gate parameters).
StainMapping stain_mapping_from(const CommandLine& cl);
// The same with the estimates the options ask for (--estimate-vectors, --gate-floor auto) taken from `sample`
// (pipeline/stain_estimation.hpp), each estimate's outcome printed to stderr as a note.
StainMapping stain_mapping_from(const CommandLine& cl, ConstRgbView sample);

}  // namespace scalestain::cli
