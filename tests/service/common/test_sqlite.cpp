#include "service/common/database.hpp"

#include <gtest/gtest.h>

#include "pipeline/base/error.hpp"
#include "store_test_support.hpp"

namespace scalestain {
namespace {

using test::code_of;
using test::TempDir;

std::int64_t scalar(Database& db, const char* sql) {
    Statement s = db.prepare(sql);
    EXPECT_TRUE(s.step()) << sql;
    return s.column_int64(0);
}

TEST(Sqlite, OpensWithWalFullSyncAndForeignKeys) {
    TempDir dir;
    Database db = Database::open_sqlite(dir / "a.sqlite");
    Statement mode = db.prepare("PRAGMA journal_mode");
    ASSERT_TRUE(mode.step());
    EXPECT_EQ(mode.column_text(0), "wal");
    EXPECT_EQ(scalar(db, "PRAGMA synchronous"), 2);  // FULL
    EXPECT_EQ(scalar(db, "PRAGMA foreign_keys"), 1);
    EXPECT_EQ(scalar(db, "PRAGMA busy_timeout"), 10000);
}

TEST(Sqlite, BindsByIndexAndNumberAndReadsColumns) {
    TempDir dir;
    Database db = Database::open_sqlite(dir / "a.sqlite");
    db.exec("CREATE TABLE t (i INTEGER, d REAL, s TEXT, n INTEGER)");
    db.prepare("INSERT INTO t VALUES (?, ?, ?, ?)")
        .bind(1, std::int64_t(1) << 40)
        .bind(2, 0.25)
        .bind(3, std::string("h\xc3\xa9llo"))
        .bind(4, std::optional<std::int64_t>())
        .run();
    EXPECT_EQ(db.changes(), 1);
    Statement returning = db.prepare("INSERT INTO t VALUES (?2, ?3, ?1, ?4) RETURNING rowid");
    returning.bind(1, "x").bind(2, 7).bind(3, 1.5).bind(4, std::optional<std::int64_t>(9));
    ASSERT_TRUE(returning.step());
    EXPECT_EQ(returning.column_int64(0), 2);
    returning.reset();

    Statement rows = db.prepare("SELECT i, d, s, n FROM t ORDER BY rowid");
    ASSERT_TRUE(rows.step());
    EXPECT_EQ(rows.column_int64(0), std::int64_t(1) << 40);
    EXPECT_DOUBLE_EQ(rows.column_double(1), 0.25);
    EXPECT_EQ(rows.column_text(2), "h\xc3\xa9llo");
    EXPECT_TRUE(rows.column_is_null(3));
    EXPECT_EQ(rows.column_optional_int64(3), std::nullopt);
    ASSERT_TRUE(rows.step());
    EXPECT_EQ(rows.column_int64(0), 7);
    EXPECT_EQ(rows.column_text(2), "x");
    EXPECT_EQ(rows.column_optional_int64(3), 9);
    EXPECT_FALSE(rows.step());

    rows.reset();
    EXPECT_TRUE(rows.step());  // a reset statement runs again from the first row
    EXPECT_EQ(rows.column_text(2), "h\xc3\xa9llo");
}

TEST(Sqlite, TransactionRollsBackUnlessCommitted) {
    TempDir dir;
    {
        Database db = Database::open_sqlite(dir / "a.sqlite");
        db.exec("CREATE TABLE t (v INTEGER)");
        {
            Transaction tx(db);
            db.exec("INSERT INTO t VALUES (1)");
        }
        EXPECT_EQ(scalar(db, "SELECT count(*) FROM t"), 0);
        {
            Transaction tx(db);
            db.exec("INSERT INTO t VALUES (2)");
            tx.commit();
        }
        try {
            Transaction tx(db);
            db.exec("INSERT INTO t VALUES (3)");
            throw std::runtime_error("abandon");
        } catch (const std::runtime_error&) {}
    }
    Database reopened = Database::open_sqlite(dir / "a.sqlite");
    EXPECT_EQ(scalar(reopened, "SELECT count(*) FROM t"), 1);
    EXPECT_EQ(scalar(reopened, "SELECT v FROM t"), 2);
}

TEST(Sqlite, ErrorsCarryTheSqlAndAFittingCode) {
    TempDir dir;
    Database db = Database::open_sqlite(dir / "a.sqlite");
    {
        const test::ThrownError e = test::error_of([&] { db.prepare("SELEKT 1"); });
        EXPECT_EQ(e.code, ErrorCode::Io);
        EXPECT_NE(e.message.find("SELEKT 1"), std::string::npos) << e.message;
        EXPECT_NE(e.message.find("syntax error"), std::string::npos) << e.message;
    }
    db.exec("CREATE TABLE t (v INTEGER UNIQUE)");
    db.exec("INSERT INTO t VALUES (1)");
    EXPECT_EQ(code_of([&] { db.exec("INSERT INTO t VALUES (1)"); }), ErrorCode::Io);
    EXPECT_EQ(code_of([&] { db.prepare("SELECT ?").bind(2, 1); }), ErrorCode::Io);
}

TEST(Sqlite, FullDatabaseIsResourceExhausted) {
    TempDir dir;
    Database db = Database::open_sqlite(dir / "a.sqlite");
    db.exec("CREATE TABLE t (v BLOB)");
    db.exec("INSERT INTO t VALUES (1)");
    const std::int64_t pages = scalar(db, "PRAGMA page_count");
    db.exec("PRAGMA max_page_count=" + std::to_string(pages + 2));
    Statement insert = db.prepare("INSERT INTO t VALUES (zeroblob(1000000))");
    EXPECT_EQ(code_of([&] { insert.run(); }), ErrorCode::ResourceExhausted);
    EXPECT_EQ(scalar(db, "SELECT count(*) FROM t"), 1);  // the earlier row is intact
}

TEST(Sqlite, NotADatabaseIsCorruptData) {
    TempDir dir;
    test::write_bytes(dir / "junk.sqlite", std::string(8192, 'x'));
    EXPECT_EQ(code_of([&] { Database db = Database::open_sqlite(dir / "junk.sqlite"); }), ErrorCode::CorruptData);
}

// Storage failing under the database is not the statement's fault: Unavailable, retried later by callers
// that can wait (the job workers).
TEST(Sqlite, DatabaseThatCannotBeOpenedIsUnavailable) {
    TempDir dir;
    EXPECT_EQ(code_of([&] { Database db = Database::open_sqlite(dir / "no/such/folder/a.sqlite"); }),
              ErrorCode::Unavailable);
}

TEST(Sqlite, ImmediateTransactionHoldsTheWriteLockAgainstAnotherConnection) {
    TempDir dir;
    Database first = Database::open_sqlite(dir / "a.sqlite");
    first.exec("CREATE TABLE t (v INTEGER)");
    Database second = Database::open_sqlite(dir / "a.sqlite", /*busy_timeout_ms=*/50);
    Transaction tx(first);
    EXPECT_EQ(code_of([&] { Transaction blocked(second); }), ErrorCode::Unavailable);
    // Readers are not blocked by the writer (WAL).
    EXPECT_EQ(scalar(second, "SELECT count(*) FROM t"), 0);
    tx.commit();
    Transaction now_free(second);
    now_free.commit();
}

}  // namespace
}  // namespace scalestain
