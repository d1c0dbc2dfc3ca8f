// `scalestain pyramid`: the importance map of one image and its max-subsampled levels down to 1x1, as PNG.
// A single still image fits in memory, so the levels are made whole; slides go through the streaming
// PyramidBuilder instead (`scalestain convert`).
#include <cstdio>
#include <filesystem>

#include "pipeline/codecs/codec_png.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/codecs/image_codec.hpp"
#include "pipeline/subsample.hpp"
#include "service/cli/commands.hpp"
#include "service/cli/stain_options.hpp"
#include "pipeline/base/file_io.hpp"

namespace scalestain::cli {

int run_pyramid(const Args& args) {
    OptionSpec spec;
    add_stain_options(spec);
    const CommandLine cl(args, spec);
    if (cl.help()) {
        std::printf(
            "usage: scalestain pyramid --stain NAME --channel NAME IN OUTDIR\n\n"
            "Writes OUTDIR/level-0.png, the 8-bit importance map of IN (PNG or JPEG), then level-1.png,\n"
            "level-2.png ... each keeping the maximum of every 2x2 block of the level above (odd edges keep\n"
            "the maximum of the pixels that exist), down to a 1x1 level. OUTDIR is created if needed.\n\n"
            "options:\n%s",
            stain_options_help().c_str());
        return 0;
    }
    cl.expect_positionals(2, "scalestain pyramid --stain NAME --channel NAME IN OUTDIR");
    stain_mapping_from(cl);  // the options checked before the image is read
    const std::string& in = cl.positionals()[0];
    const std::filesystem::path out_dir = cl.positionals()[1];

    const RgbImage image = decode_rgb(read_file(in));
    const StainMapping mapping = stain_mapping_from(cl, image.view());  // estimated from the image where asked
    std::error_code ec;
    std::filesystem::create_directories(out_dir, ec);
    if (ec) throw Error(ErrorCode::Io, "cannot create " + out_dir.string() + ": " + ec.message());

    GrayImage level = mapping.map(image.view());
    for (int index = 0;; ++index) {
        const std::string path = (out_dir / ("level-" + std::to_string(index) + ".png")).string();
        write_file_atomic(path, encode_png(level.view()));
        std::printf("%s %dx%d\n", path.c_str(), level.width(), level.height());
        if (level.width() == 1 && level.height() == 1) break;
        GrayImage next(half_size(level.width()), half_size(level.height()));
        max_subsample_2x2(level.view(), next.view());
        level = std::move(next);
    }
    return 0;
}

}  // namespace scalestain::cli
