// `scalestain deconvolve`: one image in, its 8-bit importance map out as PNG.
#include <cstdio>

#include "pipeline/codecs/codec_png.hpp"
#include "pipeline/codecs/image_codec.hpp"
#include "service/cli/commands.hpp"
#include "service/cli/stain_options.hpp"
#include "pipeline/base/file_io.hpp"

namespace scalestain::cli {

int run_deconvolve(const Args& args) {
    OptionSpec spec;
    add_stain_options(spec);
    const CommandLine cl(args, spec);
    if (cl.help()) {
        std::printf(
            "usage: scalestain deconvolve --stain NAME --channel NAME IN OUT.png\n\n"
            "Writes the 8-bit importance map of one stain channel of IN (PNG or JPEG): colour\n"
            "deconvolution (Ruifrok & Johnston) to the channel's concentration, mapped linearly to\n"
            "0..255 and gated as the start level of 'scalestain convert' is (see --gate).\n\noptions:\n%s",
            stain_options_help().c_str());
        return 0;
    }
    cl.expect_positionals(2, "scalestain deconvolve --stain NAME --channel NAME IN OUT.png");
    stain_mapping_from(cl);  // the options checked before the image is read
    const std::string& in = cl.positionals()[0];
    const std::string& out = cl.positionals()[1];
    const RgbImage image = decode_rgb(read_file(in));
    const StainMapping mapping = stain_mapping_from(cl, image.view());  // estimated from the image where asked
    const GrayImage map = mapping.map(image.view());
    write_file_atomic(out, encode_png(map.view()));
    return 0;
}

}  // namespace scalestain::cli
