#include "service/cli/stain_options.hpp"

#include <cstdio>

#include "pipeline/stain_presets.hpp"

namespace scalestain::cli {

void add_stain_options(OptionSpec& spec) { spec.with_value.insert({"stain", "channel", "od-background", "od-full"}); }

std::string stain_options_help() {
    const ImportanceRange defaults;
    char text[640];
    std::snprintf(
        text, sizeof text,
        "  --stain NAME|VECTORS   a preset (see 'scalestain stains') or 'name:r,g,b;name:r,g,b[;name:r,g,b]'\n"
        "  --channel NAME         the target stain's channel, e.g. dab\n"
        "  --od-background C      concentration mapped to 0 (default %g: glass, and the\n"
        "                         counterstain's faint bleed-through)\n"
        "  --od-full C            concentration mapped to 255 (default %g)\n",
        defaults.od_background, defaults.od_full);
    return text;
}

Deconvolver deconvolver_from(const CommandLine& cl) {
    const StainMatrix matrix = stain_matrix_from_spec(cl.required("stain"));
    const ImportanceRange defaults;
    ImportanceRange range;
    range.od_background = cl.real_or("od-background", defaults.od_background, -10.0, 10.0);
    range.od_full = cl.real_or("od-full", defaults.od_full, -10.0, 10.0);
    return Deconvolver(matrix, cl.required("channel"), range);
}

}  // namespace scalestain::cli
