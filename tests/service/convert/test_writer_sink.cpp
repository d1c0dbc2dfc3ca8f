// WriterSink: tiles encoded on several threads and written in builder order give the same files, byte for
// byte, as DerivedSeriesWriter::add_tile on one thread; an error on a tile reaches the caller.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "service/convert/detail/writer_sink.hpp"
#include "pipeline/base/error.hpp"
#include "temp_dir.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

// A 700 x 520 start level in 128-pixel tiles (6 x 5, partial edge tiles) and two max-2x2 reductions, in
// JPEG 2000 lossless: the codec whose encoding the sink spreads over threads.
DerivedSeriesSpec spec_into(const std::string& out) {
    DerivedSeriesSpec spec;
    spec.representative_source_path = std::string(SCALESTAIN_TEST_DATA) + "/dicom/w2d_raw.dicom";
    spec.source_instances = {{"1.2.840.10008.5.1.4.1.1.77.1.6",
                              "1.2.276.0.7230010.3.1.4.296485376.51.1646689308.999332",
                              "1.2.276.0.7230010.3.1.3.296485376.51.1646689307.999331",
                              "1.2.276.0.7230010.3.1.2.296485376.51.1646689307.999330"}};
    spec.study_instance_uid = spec.source_instances[0].study_instance_uid;
    spec.frame_of_reference_uid = "1.2.826.0.1.3680043.8.498.99";
    spec.pixel_spacing_row_mm = spec.pixel_spacing_column_mm = 0.001;
    spec.levels = {{700, 520, 1}, {350, 260, 2}, {175, 130, 4}};
    spec.tile_columns = spec.tile_rows = 128;
    spec.stain.preset = "H-DAB";
    spec.stain.channel_names = {"Hematoxylin", "DAB", "residual"};
    spec.stain.od_vectors = {{{0.650, 0.704, 0.286}, {0.268, 0.570, 0.776}, {0.711, 0.424, 0.562}}};
    spec.stain.target_channel = 1;
    spec.stain.od_background = 0.15;
    spec.stain.od_full = 1.2;
    spec.stain.start_pixel_spacing_row_mm = spec.stain.start_pixel_spacing_column_mm = 0.001;
    spec.stain.software_version = "test";
    spec.stain.sensitivity_label = "10x";
    spec.codec = FrameCodec::Jpeg2000Lossless;
    spec.output_directory = out;
    spec.content_datetime = "20240102030405";
    return spec;
}

// Tile (tx, ty) of `level`, full size as the builder sends it; pixels past the level's edge are 0. Sparse
// disks on a textured background, so that frames differ in content and in encoded length (and some are
// all zero, which the JPEG 2000 encoder answers from its cache).
GrayImage tile_pixels(const DerivedSeriesSpec& spec, int level, int tx, int ty) {
    GrayImage tile(spec.tile_columns, spec.tile_rows);
    const DerivedLevel& size = spec.levels[std::size_t(level)];
    for (int y = 0; y < spec.tile_rows; ++y)
        for (int x = 0; x < spec.tile_columns; ++x) {
            const int gx = tx * spec.tile_columns + x, gy = ty * spec.tile_rows + y;
            const bool inside = gx < size.columns && gy < size.rows;
            const bool stained = (gx / 40 + gy / 40 + level) % 5 == 0;
            tile.at(x, y) = inside && stained ? std::uint8_t((gx * 31 + gy * 17 + level) % 251) : 0;
        }
    return tile;
}

// Every tile of every level, level by level, in TILED_FULL order, through `add`.
template <class Add>
void feed(const DerivedSeriesSpec& spec, Add&& add) {
    for (int l = 0; l < int(spec.levels.size()); ++l) {
        const DerivedLevel& size = spec.levels[std::size_t(l)];
        for (int ty = 0; ty * spec.tile_rows < size.rows; ++ty)
            for (int tx = 0; tx * spec.tile_columns < size.columns; ++tx) {
                const GrayImage pixels = tile_pixels(spec, l, tx, ty);
                PyramidTile tile;
                tile.level = l;
                tile.column = tx;
                tile.row = ty;
                tile.valid_width = std::min(spec.tile_columns, size.columns - tx * spec.tile_columns);
                tile.valid_height = std::min(spec.tile_rows, size.rows - ty * spec.tile_rows);
                tile.pixels = pixels.view();
                add(tile);
            }
    }
}

std::vector<char> bytes_of(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(WriterSink, SeveralEncodersWriteTheFilesOfOneThread) {
    TempDir one_dir, many_dir;
    const DerivedSeriesSpec one_spec = spec_into(one_dir.path());
    DerivedSeriesWriter one(one_spec);
    feed(one_spec, [&](const PyramidTile& t) { one.add_tile(t.level, t.pixels); });
    const std::vector<WrittenInstance> expected = one.finish();

    for (unsigned encoders : {1u, 3u}) {
        SCOPED_TRACE("encoders " + std::to_string(encoders));
        fs::remove_all(many_dir.path());
        fs::create_directories(many_dir.path());
        const DerivedSeriesSpec spec = spec_into(many_dir.path());
        DerivedSeriesWriter writer(spec);
        WriterSink sink(writer, spec, 0, encoders);
        feed(spec, [&](const PyramidTile& t) { sink.write_tile(t); });
        sink.drain();
        const std::vector<WrittenInstance> written = writer.finish();
        EXPECT_EQ(sink.tiles, 30u + 9u + 4u);
        ASSERT_EQ(written.size(), expected.size());
        for (std::size_t i = 0; i < written.size(); ++i) {
            EXPECT_EQ(fs::path(written[i].path).filename(), fs::path(expected[i].path).filename());
            EXPECT_TRUE(bytes_of(written[i].path) == bytes_of(expected[i].path)) << written[i].path;
        }
    }
}

TEST(WriterSink, DropsLevelsBelowTheFirstAndRenumbersTheRest) {
    TempDir dir;
    DerivedSeriesSpec spec = spec_into(dir.path());
    DerivedSeriesSpec written_spec = spec;
    written_spec.levels.erase(written_spec.levels.begin());
    DerivedSeriesWriter writer(written_spec);
    WriterSink sink(writer, written_spec, 1, 2);
    feed(spec, [&](const PyramidTile& t) { sink.write_tile(t); });
    sink.drain();
    EXPECT_EQ(sink.tiles, 9u + 4u);
    EXPECT_EQ(writer.finish().size(), 2u);
}

TEST(WriterSink, ATileTheWriterRefusesFailsTheCaller) {
    TempDir dir;
    const DerivedSeriesSpec spec = spec_into(dir.path());
    DerivedSeriesWriter writer(spec);
    WriterSink sink(writer, spec, 0, 2);
    // A tile of the start level announced as level 5, which the writer does not have: the error comes
    // back from drain() (or from a later write_tile), never lost, and the sink still shuts down.
    GrayImage pixels = tile_pixels(spec, 0, 0, 0);
    PyramidTile tile;
    tile.level = 5;
    tile.valid_width = tile.valid_height = 128;
    tile.pixels = pixels.view();
    EXPECT_THROW(
        {
            sink.write_tile(tile);
            sink.drain();
        },
        Error);
}

}  // namespace
}  // namespace scalestain
