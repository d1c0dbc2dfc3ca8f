// The --stain / --channel / --od-background / --od-full options that every command computing an
// importance map shares, turned into a Deconvolver.
#pragma once

#include <string>

#include "pipeline/deconvolver.hpp"
#include "service/cli/command_line.hpp"

namespace scalestain::cli {

// Option names to add to a command's OptionSpec.
void add_stain_options(OptionSpec& spec);

// Help text lines describing those options, with the defaults of ImportanceRange.
std::string stain_options_help();

// Builds the deconvolver the options ask for (--stain and --channel are required). Throws Error
// (NotFound for an unknown preset or channel, InvalidArgument for bad vectors or ranges).
Deconvolver deconvolver_from(const CommandLine& cl);

}  // namespace scalestain::cli
