// DerivedPublisher over a real store, catalog and outbox (SQLite index, files), publishing real conversions
// of tests/data/dicom/w2d_raw.dicom (957x715, one pyramid; with its Parametric Map a second series): what is
// stored and queued, the withdrawal of an earlier run's series with a rejection note, and what a storage
// failure halfway leaves.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <utility>

#include "dicom/core/instance_header.hpp"
#include "dicom/read/wsi_series_reader.hpp"
#include "dicom/write/rejection_note.hpp"
#include "pipeline/base/error.hpp"
#include "service/forward/outbox.hpp"
#include "service/jobs/instance_intake.hpp"
#include "service/publish/derived_publisher.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/store/instance_store.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

const std::string kSource = std::string(SCALESTAIN_TEST_DATA) + "/dicom/w2d_raw.dicom";
const std::string kSeries = "1.2.276.0.7230010.3.1.3.296485376.51.1646689307.999331";  // w2d_raw.dicom
const std::vector<std::string> kDestinations = {"archive", "pacs"};

using Sends = std::set<std::pair<std::string, std::string>>;  // (SOP Instance UID, destination)

class DerivedPublisherTest : public ::testing::Test {
protected:
    DerivedPublisherTest()
        : root(dir / "storage"),
          store(root),
          catalog(root),
          outbox(root, OutboxPolicy{}),
          publisher(store, catalog, outbox, read_instance_meta,
                    PublisherOptions{kDestinations, [this] { ++notified; }}) {
        const std::string temp = store.new_temp_path();
        fs::copy_file(kSource, temp);
        const InstanceMeta meta = read_instance_meta(temp);
        study = meta.study_instance_uid;
        store.store(temp, meta);
    }

    // Converts the stored source into a fresh staging folder, as a job does.
    ConversionResult convert(const ConversionParams& params) {
        staging = (fs::path(root) / "tmp" / ("staging-" + std::to_string(++conversions))).string();
        fs::create_directories(staging);
        std::vector<std::string> paths;
        for (const StoredInstance& inst : catalog.instances_of_series(kSeries)) paths.push_back(inst.path);
        ConversionOptions o;
        o.threads = 2;
        o.output_directory = staging;
        o.content_datetime = "20260101120000";
        return convert_series(read_single_series(paths), params, o);
    }

    Publication publish(const ConversionResult& result) {
        return publisher.publish({7, kSeries, study, staging}, result);
    }

    // Every send the outbox holds, by leasing them all (then marking them sent: a destination received it).
    Sends send_all() {
        Sends out;
        for (const OutboxEntry& e : outbox.due(WallClock::now(), 1000)) {
            out.insert({e.sop_instance_uid, e.destination});
            outbox.mark_sent(e.id, WallClock::now());
        }
        return out;
    }

    static std::vector<WrittenInstance> written(const ConversionResult& result) {
        std::vector<WrittenInstance> out;
        for (const ConvertedPyramid& p : result.pyramids) {
            out.insert(out.end(), p.instances.begin(), p.instances.end());
            if (p.parametric_map)
                out.insert(out.end(), p.parametric_map->instances.begin(), p.parametric_map->instances.end());
        }
        return out;
    }

    static Sends sends_of(const std::vector<WrittenInstance>& instances) {
        Sends out;
        for (const WrittenInstance& w : instances)
            for (const std::string& d : kDestinations) out.insert({w.sop_instance_uid, d});
        return out;
    }

    // The derived series of the source in the index, rejection notes (KO) apart.
    std::set<std::string> derived_series(const std::string& modality_other_than = "KO") {
        std::set<std::string> out;
        for (const SeriesRecord& s : catalog.series_of_study(study))
            if (s.provenance.origin == Origin::Derived && s.provenance.derived_from_series == kSeries &&
                s.modality != modality_other_than)
                out.insert(s.series_instance_uid);
        return out;
    }

    std::vector<SeriesRecord> rejection_note_series() {
        std::vector<SeriesRecord> out;
        for (const SeriesRecord& s : catalog.series_of_study(study))
            if (s.modality == "KO") out.push_back(s);
        return out;
    }

    static ConversionParams with_parametric_map() {
        ConversionParams p;
        p.parametric_map = true;
        return p;
    }

    TempDir dir;
    std::string root;
    InstanceStore store;
    InstanceCatalog catalog;
    Outbox outbox;
    int notified = 0;
    DerivedPublisher publisher;
    std::string study;
    std::string staging;
    int conversions = 0;
};

TEST_F(DerivedPublisherTest, StoresAndIndexesEveryFileAndQueuesOneSendPerDestinationAndInstance) {
    const ConversionResult result = convert(with_parametric_map());
    ASSERT_EQ(result.pyramids.size(), 1u);
    ASSERT_TRUE(result.pyramids[0].parametric_map.has_value());
    const std::vector<WrittenInstance> files = written(result);
    ASSERT_GE(files.size(), 3u);

    const Publication published = publish(result);
    EXPECT_EQ(published.derived_series,
              (std::vector<std::string>{result.pyramids[0].series_instance_uid,
                                        result.pyramids[0].parametric_map->series_instance_uid}));
    EXPECT_EQ(published.stored, files.size());
    EXPECT_EQ(published.withdrawn, 0u);
    EXPECT_EQ(notified, 1);

    for (const WrittenInstance& w : files) {
        const std::optional<StoredInstance> stored = catalog.find_instance(w.sop_instance_uid);
        ASSERT_TRUE(stored.has_value()) << w.sop_instance_uid;
        EXPECT_TRUE(stored->path.starts_with(root + "/instances/")) << stored->path;
        EXPECT_TRUE(fs::exists(stored->path));
        EXPECT_FALSE(fs::exists(w.path)) << "moved into the store, not copied: " << w.path;
    }
    for (const std::string& series : published.derived_series) {
        const std::optional<SeriesRecord> s = catalog.find_series(series);
        ASSERT_TRUE(s.has_value()) << series;
        EXPECT_EQ(s->provenance.origin, Origin::Derived);
        EXPECT_EQ(s->provenance.derived_from_series, kSeries);
    }
    EXPECT_EQ(outbox.depth(), std::int64_t(files.size() * kDestinations.size()));
    EXPECT_EQ(send_all(), sends_of(files));
    EXPECT_TRUE(rejection_note_series().empty());

    // The same result again (a rerun after a crash): duplicates, nothing withdrawn, the sends not doubled.
    const ConversionResult again = convert(with_parametric_map());
    const Publication republished = publish(again);
    EXPECT_EQ(republished.derived_series, published.derived_series);
    EXPECT_EQ(republished.withdrawn, 0u);
    EXPECT_EQ(catalog.conflict_count(), 0);
    EXPECT_TRUE(rejection_note_series().empty());
}

TEST_F(DerivedPublisherTest, ASecondPublicationOfTheSourceWithdrawsTheStaleSeriesWithARejectionNote) {
    const ConversionResult first = convert(ConversionParams{});
    publish(first);
    const std::vector<WrittenInstance> stale = written(first);
    const std::string stale_series = first.pyramids[0].series_instance_uid;
    std::vector<std::string> stale_paths;
    for (const WrittenInstance& w : stale) stale_paths.push_back(catalog.find_instance(w.sop_instance_uid)->path);
    ASSERT_EQ(send_all(), sends_of(stale));  // both destinations received the first run's series

    ConversionParams other;
    other.range = {0.3, 1.7};  // another importance range: another derived series
    const ConversionResult second = convert(other);
    ASSERT_NE(second.pyramids[0].series_instance_uid, stale_series);
    notified = 0;
    const Publication published = publish(second);
    EXPECT_EQ(published.derived_series, std::vector<std::string>{second.pyramids[0].series_instance_uid});
    EXPECT_EQ(published.withdrawn, stale.size());
    EXPECT_EQ(notified, 1);

    // The stale series left the index, the files and the outbox; the new one is in.
    EXPECT_EQ(derived_series(), std::set<std::string>{second.pyramids[0].series_instance_uid});
    EXPECT_FALSE(catalog.find_series(stale_series).has_value());
    for (const std::string& path : stale_paths) EXPECT_FALSE(fs::exists(path)) << path;
    std::vector<std::string> stale_uids;
    for (const WrittenInstance& w : stale) stale_uids.push_back(w.sop_instance_uid);
    EXPECT_TRUE(outbox.recipients(stale_uids).empty());

    // One rejection note, stored as derived from the source, listing exactly the stale instances, queued
    // for both destinations beside the new series.
    const std::vector<SeriesRecord> notes = rejection_note_series();
    ASSERT_EQ(notes.size(), 1u);
    EXPECT_EQ(notes[0].provenance.origin, Origin::Derived);
    EXPECT_EQ(notes[0].provenance.derived_from_series, kSeries);
    const std::vector<StoredInstance> note = catalog.instances_of_series(notes[0].series_instance_uid);
    ASSERT_EQ(note.size(), 1u);
    EXPECT_EQ(note[0].meta.sop_class_uid, kKeyObjectSelectionSopClass);
    RejectionNoteSpec spec;
    for (const WrittenInstance& w : stale) spec.rejected.push_back({"", w.sop_instance_uid, stale_series, study});
    spec.derived_from_series = kSeries;
    EXPECT_EQ(note[0].meta.sop_instance_uid, rejection_note_uids(spec).sop_instance_uid);
    Sends expected = sends_of(written(second));
    for (const std::string& d : kDestinations) expected.insert({note[0].meta.sop_instance_uid, d});
    EXPECT_EQ(send_all(), expected);
}

// The store fails on the first file of the second series (its folder cannot be made): the files stored
// before stay stored and queued, the failing one is gone (the store deletes the file it was handed), the
// later ones stay in the staging folder, nothing is withdrawn and no sender is woken. Publishing a fresh
// conversion again then completes the work.
TEST_F(DerivedPublisherTest, AStorageFailureHalfwayKeepsWhatWasStoredAndWithdrawsNothing) {
    const ConversionResult first = convert(ConversionParams{});
    publish(first);
    const std::string stale_series = first.pyramids[0].series_instance_uid;
    send_all();

    ConversionParams other = with_parametric_map();
    other.range = {0.3, 1.7};
    const ConversionResult second = convert(other);
    const ConvertedPyramid& pyramid = second.pyramids[0];
    ASSERT_TRUE(pyramid.parametric_map.has_value());
    const std::vector<WrittenInstance>& maps = pyramid.parametric_map->instances;
    ASSERT_GE(maps.size(), 2u);
    const fs::path blocked = fs::path(root) / "instances" / study / pyramid.parametric_map->series_instance_uid;
    fs::create_directories(blocked.parent_path());
    std::ofstream(blocked) << "a file where the series' folder would go";

    notified = 0;
    EXPECT_THROW(publish(second), Error);
    EXPECT_EQ(notified, 0);
    for (const WrittenInstance& w : pyramid.instances) {
        EXPECT_TRUE(catalog.find_instance(w.sop_instance_uid).has_value()) << w.sop_instance_uid;
        EXPECT_FALSE(fs::exists(w.path));
    }
    for (const WrittenInstance& w : maps) EXPECT_FALSE(catalog.find_instance(w.sop_instance_uid).has_value());
    EXPECT_FALSE(fs::exists(maps.front().path));
    for (std::size_t i = 1; i < maps.size(); ++i) EXPECT_TRUE(fs::exists(maps[i].path)) << maps[i].path;
    EXPECT_EQ(send_all(), sends_of(pyramid.instances));
    EXPECT_TRUE(catalog.find_series(stale_series).has_value());
    EXPECT_TRUE(rejection_note_series().empty());

    fs::remove(blocked);
    const Publication retried = publish(convert(other));
    EXPECT_EQ(retried.derived_series,
              (std::vector<std::string>{pyramid.series_instance_uid, pyramid.parametric_map->series_instance_uid}));
    EXPECT_EQ(retried.withdrawn, written(first).size());
    EXPECT_FALSE(catalog.find_series(stale_series).has_value());
    EXPECT_EQ(rejection_note_series().size(), 1u);
    EXPECT_EQ(notified, 1);
}

}  // namespace
}  // namespace scalestain
