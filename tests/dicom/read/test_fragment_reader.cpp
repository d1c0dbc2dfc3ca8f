// FragmentReader against DCMTK's own item reads: the same bytes for every frame of real encapsulated files,
// odd-length items read as the file holds them (DCMTK pads those it loads), a refusal to place items when
// another element follows Pixel Data (the frame source then reads through DCMTK and decodes the same
// pixels), and a changed file reported as corrupt rather than read wrongly.
#include "dicom/read/fragment_reader.hpp"

#include <filesystem>
#include <fstream>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcvrobow.h>
#include <gtest/gtest.h>

#include "dicom/read/fragment_index.hpp"
#include "dicom/read/frame_source.hpp"
#include "dicom/read/wsi_series_reader.hpp"
#include "pipeline/base/error.hpp"
#include "slide_files.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

using slide_files::data_file;
using slide_files::TempDir;
using slide_files::write_variant;

// A file's pixel sequence, indexed as the frame source indexes it.
struct Indexed {
    DcmFileFormat file;
    DcmFileCache cache;
    FragmentIndex index;

    Indexed(const std::string& path, E_TransferSyntax xfer, PixelEncoding encoding) {
        slide_files::require(file.loadFile(path.c_str(), EXS_Unknown, EGL_noChange, 256).good());
        DcmDataset& ds = *file.getDataset();
        DcmElement* element = nullptr;
        slide_files::require(ds.findAndGetElement(DCM_PixelData, element).good());
        DcmPixelSequence* seq = nullptr;
        slide_files::require(
            static_cast<DcmPixelData*>(element)->getEncapsulatedRepresentation(xfer, nullptr, seq).good());
        long frames = 0;
        slide_files::require(ds.findAndGetLongInt(DCM_NumberOfFrames, frames).good());
        index = index_fragments(*seq, ds, int(frames), encoding, cache);
    }

    // The bytes of a frame as DCMTK reads them, item by item.
    std::vector<std::uint8_t> dcmtk_bytes(const FragmentRange& range) {
        std::vector<std::uint8_t> out;
        for (Uint32 i = range.first_item; i < range.first_item + range.item_count; ++i) {
            DcmPixelItem* item = index.items.at(i);
            const std::size_t at = out.size();
            out.resize(at + item->getLength());
            if (item->getLength() > 0)
                slide_files::require(item->getPartialValue(out.data() + at, 0, item->getLength(), &cache).good());
        }
        return out;
    }
};

// The base level of the slide at `path` through a FrameSource; every frame must decode.
RgbImage whole(const std::string& path) {
    const WsiSeries series = read_single_series({path});
    const WsiLevel& level = series.levels.front();
    FrameSource source;
    RgbImage image(level.grid.total_columns, level.grid.total_rows);
    EXPECT_EQ(source.read_region(level, 0, 0, image.view()), 0) << path;
    return image;
}

bool same_pixels(const RgbImage& a, const RgbImage& b) {
    return a.width() == b.width() && a.height() == b.height() &&
           std::equal(a.data(), a.data() + std::size_t(a.width()) * std::size_t(a.height()), b.data(),
                      [](Rgb8 p, Rgb8 q) { return p.r == q.r && p.g == q.g && p.b == q.b; });
}

TEST(FragmentReader, ReadsEveryFrameAsDcmtkDoes) {
    struct Case {
        const char* file;
        E_TransferSyntax xfer;
        PixelEncoding encoding;
    };
    for (const Case& c : {Case{"gmi_camelyon_jpeg.dcm", EXS_JPEGProcess1, PixelEncoding::JpegBaseline},
                          Case{"gmi_camelyon_j2k.dcm", EXS_JPEG2000LosslessOnly, PixelEncoding::Jpeg2000},
                          Case{"w2d_jpeg.dicom", EXS_JPEGProcess1, PixelEncoding::JpegBaseline}}) {
        const std::string path = data_file(c.file);
        Indexed indexed(path, c.xfer, c.encoding);
        std::optional<FragmentReader> reader = FragmentReader::open(path, indexed.index);
        ASSERT_TRUE(reader.has_value()) << c.file << ": items not placed";
        ASSERT_FALSE(indexed.index.frames.empty());
        std::vector<std::uint8_t> bytes;
        for (std::size_t f = 0; f < indexed.index.frames.size(); ++f) {
            reader->read(indexed.index.frames[f], bytes);
            const std::vector<std::uint8_t> expected = indexed.dcmtk_bytes(indexed.index.frames[f]);
            ASSERT_FALSE(expected.empty()) << c.file << " frame " << f;
            ASSERT_EQ(bytes, expected) << c.file << " frame " << f;
        }
    }
}

// gmi_camelyon_jpeg.dcm rewritten byte by byte with every frame split into two odd-length items, 201
// bytes (small enough for DCMTK to load, which pads it to 202) and the rest, after an empty offset table.
// Returns the frames' codestreams as the original holds them.
std::vector<std::vector<std::uint8_t>> write_odd_split(const std::string& target) {
    const std::string source = data_file("gmi_camelyon_jpeg.dcm");
    Indexed original(source, EXS_JPEGProcess1, PixelEncoding::JpegBaseline);
    std::ifstream in(source, std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::uint64_t items = 8;  // the sequence delimiter
    for (DcmPixelItem* item : original.index.items) items += 8 + item->getLength();
    const std::size_t start = bytes.size() - std::size_t(items);  // the first item, after the element header
    std::vector<std::vector<std::uint8_t>> frames;
    std::vector<std::uint8_t> out(bytes.begin(), bytes.begin() + std::ptrdiff_t(start));
    auto item = [&out](const std::uint8_t* value, std::uint32_t length) {
        const std::uint8_t header[8] = {0xFE,
                                        0xFF,
                                        0x00,
                                        0xE0,
                                        std::uint8_t(length),
                                        std::uint8_t(length >> 8),
                                        std::uint8_t(length >> 16),
                                        std::uint8_t(length >> 24)};
        out.insert(out.end(), header, header + 8);
        out.insert(out.end(), value, value + length);
    };
    item(nullptr, 0);
    for (const FragmentRange& range : original.index.frames) {
        frames.push_back(original.dcmtk_bytes(range));
        const std::vector<std::uint8_t>& f = frames.back();
        slide_files::require(f.size() > 400 && f.size() % 2 == 0);
        item(f.data(), 201);
        item(f.data() + 201, std::uint32_t(f.size() - 201));
    }
    const std::uint8_t delimiter[8] = {0xFE, 0xFF, 0xDD, 0xE0, 0, 0, 0, 0};
    out.insert(out.end(), delimiter, delimiter + 8);
    std::ofstream(target, std::ios::binary)
        .write(reinterpret_cast<const char*>(out.data()), std::streamsize(out.size()));
    return frames;
}

TEST(FragmentReader, OddLengthItemsAreReadAsTheFileHoldsThem) {
    TempDir dir;
    const std::string odd = dir.file("odd.dcm");
    const std::vector<std::vector<std::uint8_t>> frames = write_odd_split(odd);
    Indexed indexed(odd, EXS_JPEGProcess1, PixelEncoding::JpegBaseline);
    ASSERT_EQ(indexed.index.frames.size(), frames.size());
    // DCMTK padded the loaded 201-byte items: its lengths are not the file's.
    ASSERT_EQ(indexed.index.items.at(1)->getLength(), 202u);
    std::optional<FragmentReader> reader = FragmentReader::open(odd, indexed.index);
    ASSERT_TRUE(reader.has_value()) << "odd items not placed";
    std::vector<std::uint8_t> bytes;
    for (std::size_t f = 0; f < frames.size(); ++f) {
        ASSERT_EQ(indexed.index.frames[f].item_count, 2u) << "frame " << f;
        reader->read(indexed.index.frames[f], bytes);
        EXPECT_EQ(bytes, frames[f]) << "frame " << f;
    }
    // And through the frame source: the pixels of the original, no frame broken.
    EXPECT_TRUE(same_pixels(whole(data_file("gmi_camelyon_jpeg.dcm")), whole(odd)));
}

TEST(FragmentReader, AnElementAfterPixelDataLeavesTheReadingToDcmtk) {
    TempDir dir;
    const std::string padded = dir.file("padded.dcm");
    // Data Set Trailing Padding (FFFC,FFFC) sorts after Pixel Data.
    write_variant(data_file("gmi_camelyon_jpeg.dcm"), padded, [](DcmDataset& ds) {
        auto* padding = new DcmOtherByteOtherWord(DcmTag(DCM_DataSetTrailingPadding, EVR_OB));
        const std::vector<Uint8> zeros(64, 0);
        slide_files::require(padding->putUint8Array(zeros.data(), zeros.size()).good());
        slide_files::require(ds.insert(padding).good());
    });
    Indexed indexed(padded, EXS_JPEGProcess1, PixelEncoding::JpegBaseline);
    EXPECT_FALSE(FragmentReader::open(padded, indexed.index).has_value());

    // The frame source falls back to DCMTK's reads: the same pixels as from the unpadded file.
    EXPECT_TRUE(same_pixels(whole(data_file("gmi_camelyon_jpeg.dcm")), whole(padded)));
}

TEST(FragmentReader, AFileChangedUnderneathIsCorruptNotMisread) {
    TempDir dir;
    const std::string path = dir.file("copy.dcm");
    std::filesystem::copy_file(data_file("gmi_camelyon_jpeg.dcm"), path);
    Indexed indexed(path, EXS_JPEGProcess1, PixelEncoding::JpegBaseline);
    std::optional<FragmentReader> reader = FragmentReader::open(path, indexed.index);
    ASSERT_TRUE(reader.has_value());
    ASSERT_GE(indexed.index.frames.size(), 3u);
    // Overwrite the item header of frame 1 (8 bytes before its value): its read must fail, frame 0's not.
    std::vector<std::uint8_t> frame0;
    reader->read(indexed.index.frames[0], frame0);
    const std::uint64_t size = std::filesystem::file_size(path);
    std::uint64_t offset = size - 8;  // the sequence delimiter; walk back over the items after frame 1's
    for (std::size_t i = indexed.index.items.size(); i-- > indexed.index.frames[1].first_item;)
        offset -= 8 + indexed.index.items[i]->getLength();
    {
        std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
        f.seekp(std::streamoff(offset));
        f.write("\x01\x02\x03\x04\x05\x06\x07\x08", 8);
    }
    std::vector<std::uint8_t> bytes;
    reader->read(indexed.index.frames[0], bytes);
    EXPECT_EQ(bytes, frame0);
    {
        const test::ThrownError e = test::error_of([&] { reader->read(indexed.index.frames[1], bytes); });
        EXPECT_EQ(e.code, ErrorCode::CorruptData);
        EXPECT_NE(e.message.find("copy.dcm"), std::string::npos) << e.message;
    }
    // A range beyond the items is refused too.
    EXPECT_THROW(reader->read(FragmentRange{Uint32(indexed.index.items.size()), 1}, bytes), Error);
}

}  // namespace
}  // namespace scalestain
