// The SQLite backend of database.hpp: one sqlite3 connection per Database, prepared statements bound and
// stepped in place.
#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <thread>
#include <utility>

#include "pipeline/base/error.hpp"
#include "service/common/detail/database_backend.hpp"

namespace scalestain::detail {
namespace {

ErrorCode code_for(int rc) noexcept {
    switch (rc & 0xff) {
        case SQLITE_FULL:
            return ErrorCode::ResourceExhausted;
        case SQLITE_CORRUPT:
        case SQLITE_NOTADB:
            return ErrorCode::CorruptData;
        // Not the statement's fault: the same one may succeed once the storage takes writes again.
        case SQLITE_BUSY:
        case SQLITE_LOCKED:
        case SQLITE_READONLY:
        case SQLITE_IOERR:
        case SQLITE_CANTOPEN:
        case SQLITE_PERM:
            return ErrorCode::Unavailable;
        default:
            return ErrorCode::Io;
    }
}

[[noreturn]] void throw_sqlite(sqlite3* db, int rc, std::string_view what, std::string_view sql) {
    std::string message = "sqlite: ";
    message += what;
    if (!sql.empty()) {
        message += " [";
        message += sql;
        message += "]";
    }
    message += ": ";
    message += db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
    throw Error(code_for(rc), message);
}

class SqliteCursor final : public Cursor {
public:
    SqliteCursor(sqlite3* db, sqlite3_stmt* stmt, std::string sql) noexcept
        : db_(db), stmt_(stmt), sql_(std::move(sql)) {}
    ~SqliteCursor() override { sqlite3_finalize(stmt_); }

    void bind_int64(int index, std::int64_t value) override {
        check_bind(sqlite3_bind_int64(stmt_, index, value), index);
    }
    void bind_double(int index, double value) override { check_bind(sqlite3_bind_double(stmt_, index, value), index); }
    void bind_text(int index, std::string_view value) override {
        check_bind(sqlite3_bind_text64(stmt_, index, value.data(), value.size(), SQLITE_TRANSIENT, SQLITE_UTF8), index);
    }
    void bind_null(int index) override { check_bind(sqlite3_bind_null(stmt_, index), index); }

    bool step() override {
        const int rc = sqlite3_step(stmt_);
        if (rc == SQLITE_ROW) return true;
        if (rc == SQLITE_DONE) return false;
        // A failed step leaves the statement needing a reset before its next use.
        const std::string message = sqlite3_errmsg(db_);
        sqlite3_reset(stmt_);
        throw Error(code_for(rc), "sqlite: cannot run [" + sql_ + "]: " + message);
    }

    void reset() noexcept override { sqlite3_reset(stmt_); }

    std::int64_t column_int64(int column) const noexcept override { return sqlite3_column_int64(stmt_, column); }
    double column_double(int column) const noexcept override { return sqlite3_column_double(stmt_, column); }
    std::string column_text(int column) const override {
        const auto* text = sqlite3_column_text(stmt_, column);
        if (!text) return {};
        return std::string(reinterpret_cast<const char*>(text), std::size_t(sqlite3_column_bytes(stmt_, column)));
    }
    bool column_is_null(int column) const noexcept override {
        return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
    }
    const std::string& sql() const noexcept override { return sql_; }

private:
    void check_bind(int rc, int index) const {
        if (rc != SQLITE_OK) throw_sqlite(db_, rc, "cannot bind parameter " + std::to_string(index) + " of", sql_);
    }

    sqlite3* db_;
    sqlite3_stmt* stmt_;
    std::string sql_;
};

class SqliteConnection final : public Connection {
public:
    SqliteConnection(const std::string& path, int busy_timeout_ms);
    ~SqliteConnection() override {
        // Every cursor is finalized by its own destructor first (they cannot outlive a use of the
        // connection), so close_v2 only has to release the connection.
        if (db_) sqlite3_close_v2(db_);
    }

    void exec(std::string_view sql) override {
        const std::string text(sql);
        char* message = nullptr;
        const int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, &message);
        sqlite3_free(message);  // sqlite3_errmsg carries the same text
        if (rc != SQLITE_OK) throw_sqlite(db_, rc, "cannot run", text);
    }

    std::unique_ptr<Cursor> prepare(std::string_view sql) override {
        sqlite3_stmt* stmt = nullptr;
        const int rc = sqlite3_prepare_v2(db_, sql.data(), int(sql.size()), &stmt, nullptr);
        if (rc != SQLITE_OK) throw_sqlite(db_, rc, "cannot prepare", sql);
        return std::make_unique<SqliteCursor>(db_, stmt, std::string(sql));
    }

    int changes() const noexcept override { return sqlite3_changes(db_); }

    bool has_table(const std::string& name) override {
        auto cursor = prepare("SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = ?");
        cursor->bind_text(1, name);
        return cursor->step() && cursor->column_int64(0) > 0;
    }

    Dialect dialect() const noexcept override { return Dialect::Sqlite; }
    const std::string& name() const noexcept override { return path_; }
    void begin_write() override { exec("BEGIN IMMEDIATE"); }
    void commit() override { exec("COMMIT"); }
    void rollback() override { exec("ROLLBACK"); }

private:
    sqlite3* db_ = nullptr;
    std::string path_;
};

SqliteConnection::SqliteConnection(const std::string& path, int busy_timeout_ms) : path_(path) {
    const int rc =
        sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
    if (rc != SQLITE_OK) {
        // sqlite3_open_v2 hands back a handle even on failure; it carries the message and must be closed.
        std::string message = "sqlite: cannot open " + path + ": " + (db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc));
        sqlite3_close(db_);
        db_ = nullptr;
        throw Error(code_for(rc), message);
    }
    sqlite3_extended_result_codes(db_, 1);
    sqlite3_busy_timeout(db_, busy_timeout_ms);
    try {
        // journal_mode answers with a row; a file that is not a database fails here, not at open. Switching
        // a new file to WAL needs an exclusive lock, and SQLite answers "busy" at once, without its busy
        // handler, while another connection opens the same new file: retry within the busy timeout.
        const auto give_up = std::chrono::steady_clock::now() + std::chrono::milliseconds(busy_timeout_ms);
        for (int attempt = 0;; ++attempt) {
            try {
                auto mode = prepare("PRAGMA journal_mode=WAL");
                mode->step();
                if (mode->column_text(0) != "wal") {
                    throw Error(ErrorCode::Io, "sqlite: " + path + " cannot use write-ahead logging");
                }
                break;
            } catch (const Error&) {
                if ((sqlite3_errcode(db_) & 0xff) != SQLITE_BUSY || std::chrono::steady_clock::now() >= give_up) throw;
                std::this_thread::sleep_for(std::chrono::milliseconds(std::min(50, 1 << std::min(attempt, 5))));
            }
        }
        exec("PRAGMA synchronous=FULL; PRAGMA foreign_keys=ON;");
    } catch (...) {
        sqlite3_close(db_);
        db_ = nullptr;
        throw;
    }
}

}  // namespace

std::unique_ptr<Connection> connect_sqlite(const std::string& path, int busy_timeout_ms) {
    return std::make_unique<SqliteConnection>(path, busy_timeout_ms);
}

}  // namespace scalestain::detail
