#include "dicom/read/image_layout.hpp"

#include <algorithm>
#include <map>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/file_header.hpp"
#include "dicom/read/detail/instance_description.hpp"

namespace scalestain {
namespace {

// The 256-entry 8- or 16-bit palette of `item`'s Palette Color Lookup Table Sequence, scaled to 8 bits.
std::optional<std::vector<Rgb8>> palette_of(DcmItem& path) {
    DcmItem* lut = dcmtk::get_item(path, DCM_PaletteColorLookupTableSequence);
    if (!lut) return std::nullopt;
    const std::pair<DcmTagKey, DcmTagKey> tables[] = {
        {DCM_RedPaletteColorLookupTableDescriptor, DCM_RedPaletteColorLookupTableData},
        {DCM_GreenPaletteColorLookupTableDescriptor, DCM_GreenPaletteColorLookupTableData},
        {DCM_BluePaletteColorLookupTableDescriptor, DCM_BluePaletteColorLookupTableData},
    };
    std::vector<Rgb8> colours(256);
    for (int c = 0; c < 3; ++c) {
        const Uint16* descriptor = nullptr;
        unsigned long count = 0;
        if (lut->findAndGetUint16Array(tables[c].first, descriptor, &count).bad() || count < 3) return std::nullopt;
        const unsigned entries = descriptor[0] == 0 ? 65536u : descriptor[0];
        if (entries != 256 || descriptor[1] != 0 || (descriptor[2] != 8 && descriptor[2] != 16)) return std::nullopt;
        const Uint16* data = nullptr;
        if (lut->findAndGetUint16Array(tables[c].second, data, &count).bad()) return std::nullopt;
        // 16-bit entries one per word; 8-bit entries packed two to a word (PS3.3 C.7.6.3.1.6).
        const bool packed = descriptor[2] == 8 && count == 128;
        if (count < (packed ? 128u : 256u)) return std::nullopt;
        for (unsigned v = 0; v < 256; ++v) {
            const unsigned value = packed                ? (data[v / 2] >> (8 * (v % 2))) & 0xFF
                                   : descriptor[2] == 16 ? data[v] >> 8
                                                         : data[v] & 0xFF;
            (&colours[v].r)[c] = std::uint8_t(value);
        }
    }
    return colours;
}

}  // namespace

ImageLayout read_image_layout(const std::string& path) {
    const InstanceDescription d = describe_instance(path, PixelFormats::Any);
    ImageLayout layout;
    layout.flavor = d.flavor;
    layout.grid = d.grid;
    layout.samples_per_pixel = d.samples_per_pixel;
    layout.bits_allocated = d.bits_allocated;
    layout.photometric_interpretation = d.instance.photometric_interpretation;
    layout.tile_frames.assign(std::size_t(layout.grid.tiles_across()) * std::size_t(layout.grid.tiles_down()), 0);
    if (d.frames.empty()) {
        // An associated image (label, overview, thumbnail): its frames in TILED_FULL order.
        for (int f = 0; f < d.instance.number_of_frames && f < int(layout.tile_frames.size()); ++f)
            layout.tile_frames[std::size_t(f)] = f + 1;
    } else {
        // The first optical path and the lowest focal plane, as the converter reads a level.
        const std::string& optical_path = d.frames.front().optical_path;
        double plane = d.frames.front().plane_key;
        for (const FramePlacement& p : d.frames)
            if (p.optical_path == optical_path) plane = std::min(plane, p.plane_key);
        for (const FramePlacement& p : d.frames)
            if (p.optical_path == optical_path && p.plane_key == plane &&
                !layout.tile_frames[std::size_t(p.tile_index)])
                layout.tile_frames[std::size_t(p.tile_index)] = p.frame + 1;
    }
    const FileHeader header = read_file_header(path);
    if (DcmItem* optical = dcmtk::get_item(header.dataset(), DCM_OpticalPathSequence))
        layout.palette = palette_of(*optical);
    return layout;
}

}  // namespace scalestain
