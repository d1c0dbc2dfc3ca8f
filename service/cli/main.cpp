// scalestain: the offline command-line tool. Each command lives in its own file; this only dispatches and
// turns errors into one line on stderr and an exit code.
#include <cstdio>
#include <exception>
#include <string_view>

#include "pipeline/base/error.hpp"
#include "service/cli/commands.hpp"
#include "service/common/error_status.hpp"

namespace {

struct Command {
    std::string_view name;
    std::string_view summary;
    int (*run)(const scalestain::cli::Args&);
};

constexpr Command kCommands[] = {
    {"stains", "list the stain presets with their channels and optical-density vectors", scalestain::cli::run_stains},
    {"deconvolve", "write the 8-bit importance map of one stain channel of a PNG or JPEG image",
     scalestain::cli::run_deconvolve},
    {"pyramid", "write the importance map and its max-subsampled levels down to 1x1 as PNG files",
     scalestain::cli::run_pyramid},
    {"info", "describe the DICOM WSI series in files or folders, with any Scale Stain metadata",
     scalestain::cli::run_info},
    {"convert", "write the Scale Stain derived series of DICOM WSI files or folders", scalestain::cli::run_convert},
    {"synth", "write a synthetic H-DAB slide with ground truth as a DICOM WSI series (and a TIFF)",
     scalestain::cli::run_synth},
    {"token", "add a bearer token for scalestaind's HTTP (token add --file F --name N --role R)",
     scalestain::cli::run_token},
    {"job", "list or retry the jobs of a running scalestaind (job retry ID --url URL)", scalestain::cli::run_job},
};

void usage(std::FILE* out) {
    std::fprintf(out, "usage: scalestain COMMAND [OPTIONS] [ARGS]\n\ncommands:\n");
    for (const auto& c : kCommands)
        std::fprintf(out, "  %-12.*s %.*s\n", int(c.name.size()), c.name.data(), int(c.summary.size()),
                     c.summary.data());
    std::fprintf(out, "\n'scalestain COMMAND --help' describes a command. Version %s.\n", SCALESTAIN_VERSION);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        usage(stderr);
        return 64;
    }
    const std::string_view name = argv[1];
    if (name == "--help" || name == "-h" || name == "help") {
        usage(stdout);
        return 0;
    }
    if (name == "--version") {
        std::printf("scalestain %s\n", SCALESTAIN_VERSION);
        return 0;
    }
    for (const auto& c : kCommands) {
        if (c.name != name) continue;
        const scalestain::cli::Args args(argv + 2, argv + argc);
        try {
            return c.run(args);
        } catch (const scalestain::Error& e) {
            std::fprintf(stderr, "scalestain %s: %s\n", argv[1], e.what());
            return scalestain::exit_code(e.code());
        } catch (const std::exception& e) {
            std::fprintf(stderr, "scalestain %s: internal error: %s\n", argv[1], e.what());
            return 70;
        }
    }
    std::fprintf(stderr, "scalestain: unknown command '%s' (try 'scalestain --help')\n", argv[1]);
    return 64;
}
