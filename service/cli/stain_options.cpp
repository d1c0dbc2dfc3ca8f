#include "service/cli/stain_options.hpp"

#include <cstdio>

#include "pipeline/base/error.hpp"
#include "pipeline/stain_presets.hpp"

namespace scalestain::cli {

void add_stain_options(OptionSpec& spec) {
    spec.with_value.insert({"stain", "channel", "od-background", "od-full", "gate", "gate-size", "gate-floor"});
}

std::string stain_options_help() {
    const ImportanceRange defaults;
    const ImportanceGate gate;
    char text[1400];
    std::snprintf(
        text, sizeof text,
        "  --stain NAME|VECTORS   a preset (see 'scalestain stains') or 'name:r,g,b;name:r,g,b[;name:r,g,b]'\n"
        "  --channel NAME         the target stain's channel, e.g. dab\n"
        "  --od-background C      concentration at or above which a pixel is always kept (default %g; with\n"
        "                         --gate none, the concentration mapped to 0: below it lie glass and the\n"
        "                         counterstain's faint bleed-through)\n"
        "  --od-full C            concentration mapped to 255 (default %g)\n"
        "  --gate KIND            %s (default): a pixel below --od-background is kept when the median\n"
        "                         concentration of its neighbourhood reaches --gate-floor (faint but\n"
        "                         coherent stain: weakly positive cells), its value mapped linearly from\n"
        "                         --gate-floor (0) to --od-full (255); none: the plain linear map from\n"
        "                         --od-background\n"
        "  --gate-size N          side of the median's neighbourhood, odd, 3..9 (default %d)\n"
        "  --gate-floor C         the median gate's floor, below --od-background (default %g)\n",
        defaults.od_background, defaults.od_full, std::string(gate_kind_name(gate.kind)).c_str(), gate.size,
        gate.od_floor);
    return text;
}

StainMapping stain_mapping_from(const CommandLine& cl) {
    const StainMatrix matrix = stain_matrix_from_spec(cl.required("stain"));
    const ImportanceRange defaults;
    ImportanceRange range;
    range.od_background = cl.real_or("od-background", defaults.od_background, -10.0, 10.0);
    range.od_full = cl.real_or("od-full", defaults.od_full, -10.0, 10.0);
    ImportanceGate gate;
    if (const auto kind = cl.value("gate")) {
        const auto parsed = parse_gate_kind(*kind);
        if (!parsed) throw Error(ErrorCode::InvalidArgument, "--gate must be median or none, got " + *kind);
        gate.kind = *parsed;
    }
    gate.size = int(cl.integer_or("gate-size", gate.size, 3, 9));
    gate.od_floor = cl.real_or("gate-floor", gate.od_floor, 0.0, 10.0);
    const GateLevels levels = gate_levels(gate, range);
    // The range is checked as given too: a gate must not make an empty range acceptable.
    Deconvolver(matrix, cl.required("channel"), range);
    return StainMapping{Deconvolver(matrix, cl.required("channel"), gated_range(gate, range)), range, gate, levels};
}

}  // namespace scalestain::cli
