// `scalestain stains`: the presets, their channels, normalised OD vectors and display colours.
#include <cstdio>

#include "pipeline/stain_presets.hpp"
#include "service/cli/command_line.hpp"
#include "service/cli/commands.hpp"

namespace scalestain::cli {

int run_stains(const Args& args) {
    const CommandLine cl(args, {});
    if (cl.help()) {
        std::puts(
            "usage: scalestain stains\n\n"
            "Lists the stain presets: for each, its channels with the normalised optical-density vector\n"
            "(R, G, B) and the colour a unit concentration transmits. A channel marked (completed) is the\n"
            "third vector derived from the other two. Names are matched without regard to case wherever a\n"
            "--stain or --channel is asked for; custom vectors are given as 'name:r,g,b;name:r,g,b'.");
        return 0;
    }
    cl.expect_positionals(0, "scalestain stains");
    for (const StainPreset& preset : stain_presets()) {
        const StainMatrix m = preset_stain_matrix(preset.name);
        std::printf("%.*s  (%.*s)\n", int(preset.name.size()), preset.name.data(), int(preset.description.size()),
                    preset.description.data());
        for (std::size_t c = 0; c < 3; ++c) {
            const Vec3& od = m.rows()[c];
            const Rgb8 colour = m.display_colour(c);
            std::printf("  %-18s od %.4f %.4f %.4f  colour #%02x%02x%02x%s\n", m.channel_names()[c].c_str(), od[0],
                        od[1], od[2], colour.r, colour.g, colour.b, int(c) >= m.given_count() ? "  (completed)" : "");
        }
    }
    return 0;
}

}  // namespace scalestain::cli
