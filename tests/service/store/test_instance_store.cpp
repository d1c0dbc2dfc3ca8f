#include "service/store/instance_store.hpp"

#include <gtest/gtest.h>
#include <sys/mount.h>

#include <cstring>
#include <filesystem>

#include "pipeline/base/sha256.hpp"
#include "pipeline/base/error.hpp"
#include "service/store/data_set_bytes.hpp"
#include "service/store/instance_catalog.hpp"
#include "service/store/storage_layout.hpp"
#include "index_backends_support.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

std::string sha_of(const std::string& bytes) { return to_hex(sha256(bytes)); }

// Writes an instance into a fresh temp file of the store; returns the temp path.
std::string incoming(InstanceStore& store, const std::string& bytes) {
    const std::string temp = store.new_temp_path();
    test::write_bytes(temp, bytes);
    return temp;
}

TEST(StorageLayout, AcceptsOnlyDicomUids) {
    EXPECT_TRUE(is_valid_uid("1.2.840.10008.1.2"));
    EXPECT_TRUE(is_valid_uid("2.25.0"));
    EXPECT_FALSE(is_valid_uid(""));
    EXPECT_FALSE(is_valid_uid("../etc"));
    EXPECT_FALSE(is_valid_uid("1..2"));
    EXPECT_FALSE(is_valid_uid(".1"));
    EXPECT_FALSE(is_valid_uid("1.2."));
    EXPECT_FALSE(is_valid_uid("1.2/3"));
    EXPECT_FALSE(is_valid_uid(std::string(65, '1')));
    EXPECT_TRUE(is_valid_uid(std::string(64, '1')));
}

class InstanceStoreTest : public test::IndexBackendTest {};
SCALESTAIN_ON_BOTH_BACKENDS(InstanceStoreTest);
class InstanceCatalogTest : public test::IndexBackendTest {};
SCALESTAIN_ON_BOTH_BACKENDS(InstanceCatalogTest);

TEST_P(InstanceStoreTest, StoresDurablyUnderTheLayoutAndIndexes) {
    InstanceStore store(index());
    const InstanceMeta meta = test::make_meta("1.2.3", "1.2.3.4", "1.2.3.4.5");
    const std::string bytes = test::instance_bytes(meta, 5000, 7);
    const std::string temp = incoming(store, bytes);
    EXPECT_EQ(fs::path(temp).parent_path(), fs::path(dir / "tmp"));

    const StoreResult r = store.store(temp, meta);
    EXPECT_EQ(r.outcome, StoreOutcome::Stored);
    EXPECT_EQ(r.path, dir / "instances/1.2.3/1.2.3.4/1.2.3.4.5.dcm");
    EXPECT_EQ(r.sha256, sha_of(bytes));
    EXPECT_EQ(r.size_bytes, bytes.size());
    EXPECT_FALSE(fs::exists(temp));
    EXPECT_EQ(test::read_bytes(r.path), bytes);

    InstanceCatalog catalog(index());
    const auto found = catalog.find_instance("1.2.3.4.5");
    ASSERT_TRUE(found);
    EXPECT_EQ(found->path, r.path);
    EXPECT_EQ(found->sha256, sha_of(bytes));
    EXPECT_EQ(found->size_bytes, bytes.size());
    EXPECT_EQ(found->meta.patient_name, "Doe^Jane");
    EXPECT_EQ(found->meta.series_number, 3);
    EXPECT_EQ(found->meta.calling_ae, "SCANNER");
    EXPECT_EQ(found->provenance.origin, Origin::Received);
    EXPECT_GT(found->received_at_ms, 0);
    EXPECT_EQ(store.usage().used_bytes, bytes.size());
    EXPECT_GT(store.usage().free_bytes, 0u);
}

TEST_P(InstanceStoreTest, RemoveWithdrawsFilesRowsAndEmptiedSeries) {
    InstanceStore store(index());
    std::vector<std::string> paths;
    for (const char* sop : {"1.2.3.4.5", "1.2.3.4.6"}) {
        const InstanceMeta meta = test::make_meta("1.2.3", "1.2.3.4", sop);
        paths.push_back(store.store(incoming(store, test::instance_bytes(meta, 100, 1)), meta).path);
    }
    const InstanceMeta other = test::make_meta("1.2.3", "1.2.3.7", "1.2.3.7.1");
    store.store(incoming(store, test::instance_bytes(other, 100, 2)), other);
    InstanceCatalog catalog(index());

    EXPECT_EQ(store.remove({"1.2.3.4.5", "9.9"}), 1u);  // an unknown UID is ignored
    EXPECT_FALSE(fs::exists(paths[0]));
    EXPECT_FALSE(catalog.find_instance("1.2.3.4.5"));
    EXPECT_TRUE(catalog.find_series("1.2.3.4"));  // one instance left
    EXPECT_EQ(store.remove({"1.2.3.4.6"}), 1u);
    EXPECT_FALSE(fs::exists(paths[1]));
    EXPECT_FALSE(catalog.find_series("1.2.3.4"));
    EXPECT_TRUE(catalog.find_instance("1.2.3.7.1"));
    // Nothing for recovery to index again.
    const RecoveryReport report = store.recover(
        [](const std::string&) -> InstanceMeta { throw Error(ErrorCode::Internal, "no file should need reading"); });
    EXPECT_TRUE(report.reindexed.empty());
    EXPECT_TRUE(report.missing.empty());
}

TEST_P(InstanceStoreTest, IdenticalResendIsADuplicateAndStoresNothingTwice) {
    InstanceStore store(index());
    const InstanceMeta meta = test::make_meta("1.2", "1.2.1", "1.2.1.1");
    const std::string bytes = test::instance_bytes(meta, 1000, 1);
    const StoreResult first = store.store(incoming(store, bytes), meta);
    const std::string again = incoming(store, bytes);
    const StoreResult second = store.store(again, meta);
    EXPECT_EQ(second.outcome, StoreOutcome::Duplicate);
    EXPECT_EQ(second.path, first.path);
    EXPECT_FALSE(fs::exists(again));
    EXPECT_TRUE(fs::is_empty(dir / "tmp"));
    EXPECT_TRUE(fs::is_empty(dir / "conflicts"));
    EXPECT_EQ(store.usage().used_bytes, bytes.size());
    EXPECT_EQ(InstanceCatalog(index()).instances_of_series("1.2.1").size(), 1u);
}

TEST_P(InstanceStoreTest, IdenticalResendRestoresAMissingAuthoritativeCopy) {
    InstanceStore store(index());
    const InstanceMeta meta = test::make_meta("1.2", "1.2.1", "1.2.1.1");
    const std::string bytes = test::instance_bytes(meta, 1000, 1);
    const StoreResult first = store.store(incoming(store, bytes), meta);
    fs::remove(first.path);
    EXPECT_EQ(store.store(incoming(store, bytes), meta).outcome, StoreOutcome::Duplicate);
    EXPECT_EQ(test::read_bytes(first.path), bytes);
    EXPECT_TRUE(fs::is_empty(dir / "tmp"));
}

TEST_P(InstanceStoreTest, DifferentObjectUnderAStoredUidIsKeptApart) {
    InstanceStore store(index());
    const InstanceMeta meta = test::make_meta("1.2", "1.2.1", "1.2.1.1");
    const std::string original = test::instance_bytes(meta, 1000, 1);
    const std::string other = test::instance_bytes(meta, 1000, 2);
    const StoreResult first = store.store(incoming(store, original), meta);
    const StoreResult conflict = store.store(incoming(store, other), meta);
    EXPECT_EQ(conflict.outcome, StoreOutcome::Conflict);
    EXPECT_EQ(conflict.path, dir / ("conflicts/1.2.1.1." + sha_of(other).substr(0, 16) + ".dcm"));
    EXPECT_EQ(test::read_bytes(conflict.path), other);
    EXPECT_EQ(test::read_bytes(first.path), original);  // the first stays authoritative
    InstanceCatalog catalog(index());
    EXPECT_EQ(catalog.find_instance("1.2.1.1")->sha256, sha_of(original));
    EXPECT_EQ(catalog.conflict_count(), 1);
    // The same conflicting object again is still a conflict, kept once.
    const std::string repeat = incoming(store, other);
    EXPECT_EQ(store.store(repeat, meta).outcome, StoreOutcome::Conflict);
    EXPECT_FALSE(fs::exists(repeat));
    EXPECT_EQ(catalog.conflict_count(), 1);
    EXPECT_EQ(store.usage().used_bytes, original.size() + other.size());
}

// A Part 10 file: preamble, "DICM", a File Meta Information group naming `implementation` (as the writer
// of the file sets it) with its Group Length, then `data_set`.
std::string part10(const std::string& implementation, const std::string& data_set, bool group_length = true) {
    const auto u16 = [](std::uint32_t v) { return std::string{char(v & 0xff), char(v >> 8 & 0xff)}; };
    const std::string name = implementation.size() % 2 ? implementation + " " : implementation;
    const std::string version = std::string("\x02\x00\x13\x00SH", 6) + u16(std::uint32_t(name.size())) + name;
    const std::string length =
        std::string("\x02\x00\x00\x00UL\x04\x00", 8) + u16(std::uint32_t(version.size())) + u16(0);
    return std::string(128, '\0') + "DICM" + (group_length ? length : "") + version + data_set;
}

TEST(DataSetBytes, FindsTheDataSetAfterTheFileMetaInformation) {
    const std::string with_length = part10("SCALESTAIN_1", "DATA");
    EXPECT_EQ(data_set_offset(with_length), with_length.size() - 4);
    const std::string walked = part10("OTHER", "DATA", false);
    EXPECT_EQ(data_set_offset(walked), walked.size() - 4);
    EXPECT_EQ(data_set_offset("FAKEDICOM 1.2 1.2.1 1.2.1.1\n"), 0u);  // a bare data set
    EXPECT_EQ(data_set_offset(with_length.substr(0, 140)), 0u);       // a head too short to tell
}

// The same instance sent by C-STORE (File Meta Information written by this node's receiver) and by
// STOW-RS (written by the client): a duplicate, not a conflict; another data set is still a conflict.
TEST_P(InstanceStoreTest, TheSameDataSetUnderAnotherFileMetaHeaderIsADuplicate) {
    InstanceStore store(index());
    const InstanceMeta meta = test::make_meta("1.2", "1.2.1", "1.2.1.1");
    const std::string data_set = test::instance_bytes(meta, 5000, 1);
    const StoreResult first = store.store(incoming(store, part10("SCALESTAIN_1", data_set)), meta);
    EXPECT_EQ(store.store(incoming(store, part10("PYDICOM 2.3.1", data_set)), meta).outcome, StoreOutcome::Duplicate);
    EXPECT_EQ(store.store(incoming(store, part10("PYDICOM 2.3.1", data_set + "x")), meta).outcome,
              StoreOutcome::Conflict);
    EXPECT_EQ(test::read_bytes(first.path), part10("SCALESTAIN_1", data_set));
    EXPECT_EQ(InstanceCatalog(index()).conflict_count(), 1);
    EXPECT_TRUE(fs::is_empty(dir / "tmp"));
}

TEST_P(InstanceStoreTest, MalformedUidIsRejectedAndTheTempFileRemoved) {
    InstanceStore store(index());
    InstanceMeta meta = test::make_meta("1.2", "../../etc", "1.2.1.1");
    const std::string temp = incoming(store, "x");
    {
        const test::ThrownError e = test::error_of([&] { store.store(temp, meta); });
        EXPECT_EQ(e.code, ErrorCode::InvalidArgument);
        EXPECT_NE(e.message.find("Series Instance UID"), std::string::npos) << e.message;
    }
    EXPECT_FALSE(fs::exists(temp));
    EXPECT_TRUE(fs::is_empty(dir / "instances"));
}

TEST_P(InstanceStoreTest, BelowMinimumFreeSpaceRefusesWithoutTouchingWhatIsStored) {
    const InstanceMeta kept = test::make_meta("1.2", "1.2.1", "1.2.1.1");
    const std::string kept_bytes = test::instance_bytes(kept, 1000, 1);
    {
        InstanceStore store(index());
        store.store(incoming(store, kept_bytes), kept);
    }
    InstanceStore full(index(), /*min_free_bytes=*/std::uint64_t(1) << 62);
    const InstanceMeta refused = test::make_meta("1.2", "1.2.1", "1.2.1.2");
    const std::string temp = incoming(full, test::instance_bytes(refused, 1000, 2));
    EXPECT_EQ(test::code_of([&] { full.store(temp, refused); }), ErrorCode::ResourceExhausted);
    EXPECT_FALSE(fs::exists(temp));
    InstanceCatalog catalog(index());
    EXPECT_FALSE(catalog.find_instance("1.2.1.2"));
    ASSERT_TRUE(catalog.find_instance("1.2.1.1"));
    EXPECT_EQ(test::read_bytes(catalog.find_instance("1.2.1.1")->path), kept_bytes);
}

// A 2 MiB tmpfs fills up for real: the index cannot grow, the store must fail cleanly.
TEST(InstanceStore, FullDiskIsResourceExhaustedAndLeavesStoredDataIntact) {
    TempDir dir;
    const std::string mnt = dir / "small";
    fs::create_directory(mnt);
    if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=2m") != 0) {
        GTEST_SKIP() << "cannot mount a tmpfs (" << std::strerror(errno) << "); free space is covered by "
                     << "BelowMinimumFreeSpaceRefusesWithoutTouchingWhatIsStored";
    }
    struct Unmount {
        std::string path;
        ~Unmount() { ::umount2(path.c_str(), MNT_DETACH); }
    } unmount{mnt};

    const std::string root = mnt + "/store";
    std::vector<std::pair<std::string, std::string>> stored;  // uid, bytes
    bool exhausted = false;
    {
        InstanceStore store(root);
        for (int i = 1; i <= 400 && !exhausted; ++i) {
            const InstanceMeta meta = test::make_meta("1.2", "1.2.1", "1.2.1." + std::to_string(i));
            const std::string bytes = test::instance_bytes(meta, 20000, unsigned(i));
            const std::string temp = store.new_temp_path();
            try {
                test::write_bytes(temp, bytes);
            } catch (const std::exception&) {
                // The receiver itself ran out of space: fill the rest with the index's work below.
                fs::remove(temp);
                break;
            }
            try {
                store.store(temp, meta);
                stored.emplace_back(meta.sop_instance_uid, bytes);
            } catch (const Error& e) {
                EXPECT_EQ(e.code(), ErrorCode::ResourceExhausted) << e.what();
                EXPECT_FALSE(fs::exists(temp));
                EXPECT_FALSE(fs::exists(root + "/" + instance_relative_path(meta)));
                exhausted = true;
            }
        }
        if (!exhausted) {
            // The file system is full to the last block: the smallest store must now fail in the index.
            const InstanceMeta meta = test::make_meta("1.2", "1.2.1", "1.2.1.9999");
            const std::string temp = store.new_temp_path();
            std::ofstream(temp) << "FAKEDICOM";
            try {
                store.store(temp, meta);
                stored.emplace_back(meta.sop_instance_uid, test::read_bytes(root + "/" + instance_relative_path(meta)));
            } catch (const Error& e) {
                EXPECT_EQ(e.code(), ErrorCode::ResourceExhausted) << e.what();
                exhausted = true;
            }
        }
    }
    EXPECT_TRUE(exhausted) << "the 2 MiB file system never filled up";
    ASSERT_FALSE(stored.empty());
    InstanceCatalog catalog(root);
    for (const auto& [uid, bytes] : stored) {
        const auto found = catalog.find_instance(uid);
        ASSERT_TRUE(found) << uid;
        EXPECT_EQ(test::read_bytes(found->path), bytes) << uid;
        EXPECT_EQ(found->sha256, sha_of(bytes)) << uid;
    }
    EXPECT_EQ(catalog.instances_of_series("1.2.1").size(), stored.size());
}

TEST_P(InstanceStoreTest, RecoveryDeletesTempFilesAndIndexesRenamedButUnindexedFiles) {
    const InstanceMeta indexed = test::make_meta("1.2", "1.2.1", "1.2.1.1");
    const InstanceMeta orphan = test::make_meta("1.2", "1.2.1", "1.2.1.2");
    const InstanceMeta lost = test::make_meta("1.2", "1.2.1", "1.2.1.3");
    const std::string orphan_bytes = test::instance_bytes(orphan, 3000, 2);
    std::string leftover;
    {
        InstanceStore store(index());
        store.store(incoming(store, test::instance_bytes(indexed, 100, 1)), indexed);
        store.store(incoming(store, test::instance_bytes(lost, 100, 3)), lost);
        // Crash before the rename: a temp file is left.
        leftover = incoming(store, "half a file");
    }
    // Crash between rename and index insert: the file is in place without a row.
    test::write_bytes(dir / instance_relative_path(orphan), orphan_bytes);
    // Outside damage: an indexed file disappeared.
    fs::remove(dir / instance_relative_path(lost));
    // Something that is not an instance at all.
    test::write_bytes(dir / "instances/1.2/1.2.1/notes.txt", "hello");

    InstanceStore store(index());
    const RecoveryReport report = store.recover(test::fake_header_reader);
    EXPECT_EQ(report.temp_files_removed, 1u);
    EXPECT_FALSE(fs::exists(leftover));
    EXPECT_EQ(report.reindexed, std::vector<std::string>{instance_relative_path(orphan)});
    EXPECT_EQ(report.unindexable, std::vector<std::string>{"instances/1.2/1.2.1/notes.txt"});
    EXPECT_EQ(report.missing, std::vector<std::string>{"1.2.1.3"});
    EXPECT_TRUE(fs::exists(dir / "instances/1.2/1.2.1/notes.txt"));  // left for an operator

    InstanceCatalog catalog(index());
    const auto found = catalog.find_instance("1.2.1.2");
    ASSERT_TRUE(found);
    EXPECT_EQ(found->sha256, sha_of(orphan_bytes));
    EXPECT_EQ(found->size_bytes, orphan_bytes.size());

    // A second recovery finds nothing new.
    const RecoveryReport again = store.recover(test::fake_header_reader);
    EXPECT_EQ(again.temp_files_removed, 0u);
    EXPECT_TRUE(again.reindexed.empty());
}

TEST_P(InstanceStoreTest, RecoveryDoesNotIndexAFileWhoseHeaderDisagreesWithItsPlace) {
    const InstanceMeta meta = test::make_meta("1.2", "1.2.1", "1.2.1.7");
    { InstanceStore store(index()); }
    fs::create_directories(dir / "instances/1.2/1.2.1");
    test::write_bytes(dir / "instances/1.2/1.2.1/1.2.1.8.dcm", test::instance_bytes(meta, 10, 1));
    InstanceStore store(index());
    const RecoveryReport report = store.recover(test::fake_header_reader);
    EXPECT_TRUE(report.reindexed.empty());
    EXPECT_EQ(report.unindexable, std::vector<std::string>{"instances/1.2/1.2.1/1.2.1.8.dcm"});
    EXPECT_FALSE(InstanceCatalog(index()).find_instance("1.2.1.7"));
}

TEST_P(InstanceCatalogTest, ListsStudiesSeriesAndInstancesInOrder) {
    InstanceStore store(index());
    auto put = [&](const std::string& study, const std::string& series, const std::string& sop,
                   std::optional<std::int64_t> series_number, std::optional<std::int64_t> instance_number,
                   const Provenance& provenance = {}) {
        InstanceMeta meta = test::make_meta(study, series, sop);
        meta.series_number = series_number;
        meta.instance_number = instance_number;
        store.store(incoming(store, test::instance_bytes(meta, 10, 1)), meta, provenance);
    };
    put("1.1", "1.1.2", "1.1.2.9", 2, 2);
    put("1.1", "1.1.2", "1.1.2.8", 2, 1);
    put("1.1", "1.1.1", "1.1.1.1", 1, std::nullopt);
    put("1.1", "1.1.3", "1.1.3.1", 3, 1, {Origin::Derived, "1.1.2"});
    put("1.2", "1.2.1", "1.2.1.1", 1, 1);

    InstanceCatalog catalog(index());
    const auto studies = catalog.studies();
    ASSERT_EQ(studies.size(), 2u);
    EXPECT_EQ(studies[0].study_instance_uid, "1.1");
    EXPECT_EQ(studies[0].series_count, 3);
    EXPECT_EQ(studies[0].instance_count, 4);
    EXPECT_EQ(studies[0].patient_id, "P-1.1");
    EXPECT_EQ(studies[1].instance_count, 1);
    EXPECT_FALSE(catalog.find_study("9.9"));

    const auto series = catalog.series_of_study("1.1");
    ASSERT_EQ(series.size(), 3u);
    EXPECT_EQ(series[0].series_instance_uid, "1.1.1");
    EXPECT_EQ(series[1].instance_count, 2);
    EXPECT_EQ(series[2].provenance.origin, Origin::Derived);
    EXPECT_EQ(series[2].provenance.derived_from_series, "1.1.2");
    EXPECT_EQ(catalog.find_series("1.1.3")->provenance.origin, Origin::Derived);
    EXPECT_TRUE(catalog.series_of_study("9.9").empty());

    const auto instances = catalog.instances_of_series("1.1.2");
    ASSERT_EQ(instances.size(), 2u);
    EXPECT_EQ(instances[0].meta.sop_instance_uid, "1.1.2.8");  // by instance number
    EXPECT_EQ(instances[1].meta.sop_instance_uid, "1.1.2.9");
    EXPECT_EQ(instances[0].path, dir / "instances/1.1/1.1.2/1.1.2.8.dcm");
    EXPECT_TRUE(catalog.instances_of_series("9.9").empty());
}

}  // namespace
}  // namespace scalestain
