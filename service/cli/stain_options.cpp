#include "service/cli/stain_options.hpp"

#include "pipeline/stain_presets.hpp"

namespace scalestain::cli {

void add_stain_options(OptionSpec& spec) {
    spec.with_value.insert({"stain", "channel", "od-background", "od-full"});
}

const char* const kStainOptionsHelp =
    "  --stain NAME|VECTORS   a preset (see 'scalestain stains') or 'name:r,g,b;name:r,g,b[;name:r,g,b]'\n"
    "  --channel NAME         the target stain's channel, e.g. dab\n"
    "  --od-background C      concentration mapped to 0 (default 0.15: glass, and the\n"
    "                         counterstain's faint bleed-through)\n"
    "  --od-full C            concentration mapped to 255 (default 1.2)\n";

Deconvolver deconvolver_from(const CommandLine& cl) {
    const StainMatrix matrix = stain_matrix_from_spec(cl.required("stain"));
    const ImportanceRange defaults;
    ImportanceRange range;
    range.od_background = cl.real_or("od-background", defaults.od_background, -10.0, 10.0);
    range.od_full = cl.real_or("od-full", defaults.od_full, -10.0, 10.0);
    return Deconvolver(matrix, cl.required("channel"), range);
}

}  // namespace scalestain::cli
