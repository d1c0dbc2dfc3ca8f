#include "service/common/index_db.hpp"

#include <gtest/gtest.h>

#include <set>
#include <thread>

#include "pipeline/base/error.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

using test::TempDir;

std::set<std::string> tables(Database& db) {
    std::set<std::string> names;
    Statement rows = db.prepare("SELECT name FROM sqlite_master WHERE type = 'table'");
    while (rows.step()) names.insert(rows.column_text(0));
    return names;
}

TEST(IndexDb, MigratesAnEmptyFileToTheCurrentSchema) {
    TempDir dir;
    Database db = open_index(index_path_for(dir.path()));
    EXPECT_EQ(index_path_for(dir.path()), dir / "index.sqlite");
    EXPECT_EQ(schema_version(db), kIndexSchemaVersion);
    const std::set<std::string> expected = {"schema_version", "studies",         "series", "instances",
                                            "conflicts",      "series_activity", "jobs",   "job_derived_series",
                                            "outbox"};
    EXPECT_EQ(tables(db), expected);
}

TEST(IndexDb, ReopeningKeepsDataAndDoesNotMigrateAgain) {
    TempDir dir;
    {
        Database db = open_index(dir / "i.sqlite");
        db.exec("INSERT INTO series_activity VALUES ('1.2', 5, 1)");
    }
    Database db = open_index(dir / "i.sqlite");
    Statement rows = db.prepare("SELECT count(*), (SELECT count(*) FROM schema_version) FROM series_activity");
    ASSERT_TRUE(rows.step());
    EXPECT_EQ(rows.column_int64(0), 1);
    EXPECT_EQ(rows.column_int64(1), 1);  // one version row, not one per open
    EXPECT_EQ(schema_version(db), kIndexSchemaVersion);
}

TEST(IndexDb, RefusesAFileFromANewerSchema) {
    TempDir dir;
    {
        Database db = open_index(dir / "i.sqlite");
        db.exec("UPDATE schema_version SET version = " + std::to_string(kIndexSchemaVersion + 1));
    }
    {
        const test::ThrownError e = test::error_of([&] { open_index(dir / "i.sqlite"); });
        EXPECT_EQ(e.code, ErrorCode::Unsupported);
        EXPECT_NE(e.message.find("newer"), std::string::npos) << e.message;
    }
}

TEST(IndexDb, SchemaEnforcesStatesAndOneQueuedJobPerSeries) {
    TempDir dir;
    Database db = open_index(dir / "i.sqlite");
    EXPECT_THROW(db.exec("INSERT INTO jobs (series_instance_uid, state, created_at) VALUES ('1.2', 'lost', 0)"), Error);
    db.exec("INSERT INTO jobs (series_instance_uid, state, created_at) VALUES ('1.2', 'queued', 0)");
    EXPECT_THROW(db.exec("INSERT INTO jobs (series_instance_uid, state, created_at) VALUES ('1.2', 'queued', 0)"),
                 Error);
    db.exec("INSERT INTO jobs (series_instance_uid, state, created_at) VALUES ('1.2', 'done', 0)");
    // Foreign keys are on: an outbox entry must name a stored instance.
    EXPECT_THROW(db.exec("INSERT INTO outbox (sop_instance_uid, destination, state, next_attempt_at, created_at)"
                         " VALUES ('9.9', 'PACS', 'pending', 0, 0)"),
                 Error);
}

TEST(IndexDb, ConcurrentFirstOpensMigrateOnce) {
    TempDir dir;
    std::vector<std::thread> threads;
    std::atomic<int> failures{0};
    for (int i = 0; i < 4; ++i) {
        threads.emplace_back([&] {
            try {
                Database db = open_index(dir / "i.sqlite");
                if (schema_version(db) != kIndexSchemaVersion) ++failures;
            } catch (const std::exception& e) {
                ADD_FAILURE() << e.what();
                ++failures;
            }
        });
    }
    for (auto& t : threads) t.join();
    EXPECT_EQ(failures.load(), 0);
    Database db = open_index(dir / "i.sqlite");
    Statement rows = db.prepare("SELECT count(*) FROM schema_version");
    ASSERT_TRUE(rows.step());
    EXPECT_EQ(rows.column_int64(0), 1);
}

}  // namespace
}  // namespace scalestain
