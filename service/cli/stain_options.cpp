#include "service/cli/stain_options.hpp"

#include <cstdio>

#include "pipeline/base/error.hpp"
#include "pipeline/stain_estimation.hpp"
#include "pipeline/stain_presets.hpp"

namespace scalestain::cli {

void add_stain_options(OptionSpec& spec) {
    spec.with_value.insert({"stain", "channel", "od-background", "od-full", "gate", "gate-size", "gate-floor"});
    spec.flags.insert("estimate-vectors");
}

std::string stain_options_help() {
    const ImportanceRange defaults;
    const ImportanceGate gate;
    char text[2200];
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
        "  --gate-floor C|auto    the median gate's floor, below --od-background (default %g); auto: from\n"
        "                         the slide's noise, the target stain's concentration where the counterstain\n"
        "                         dominates (its median plus two sigmas, within 0.05..0.15; the default\n"
        "                         when too few such pixels)\n"
        "  --estimate-vectors     estimate the two stains' vectors from the slide (Macenko et al. 2009)\n"
        "                         instead of the preset's; the preset's are kept, with a note saying why,\n"
        "                         for too little tissue, one stain absent or a vector over 25 degrees away\n",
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
    const bool estimate_floor = cl.value("gate-floor") == "auto";
    if (!estimate_floor) gate.od_floor = cl.real_or("gate-floor", gate.od_floor, 0.0, 10.0);
    const GateLevels levels = gate_levels(gate, range);
    // The range is checked as given too: a gate must not make an empty range acceptable.
    Deconvolver(matrix, cl.required("channel"), range);
    return StainMapping{Deconvolver(matrix, cl.required("channel"), gated_range(gate, range)),
                        range,
                        gate,
                        levels,
                        cl.flag("estimate-vectors"),
                        estimate_floor};
}

StainMapping stain_mapping_from(const CommandLine& cl, ConstRgbView sample) {
    const StainMapping asked = stain_mapping_from(cl);
    if (!asked.estimate_vectors && !asked.estimate_floor) return asked;
    const StainMatrix preset = stain_matrix_from_spec(cl.required("stain"));
    const SlideStain slide = estimate_slide_stain(sample, preset, asked.deconvolver.channel(), asked.gate, asked.range,
                                                  asked.estimate_vectors, asked.estimate_floor);
    for (const std::string& note : {slide.vector_note, slide.floor_note})
        if (!note.empty()) std::fprintf(stderr, "note: %s\n", note.c_str());
    return StainMapping{Deconvolver(slide.matrix, asked.deconvolver.channel(), gated_range(slide.gate, asked.range)),
                        asked.range,
                        slide.gate,
                        gate_levels(slide.gate, asked.range),
                        asked.estimate_vectors,
                        asked.estimate_floor};
}

}  // namespace scalestain::cli
