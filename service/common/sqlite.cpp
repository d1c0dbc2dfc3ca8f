#include "service/common/sqlite.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <thread>
#include <utility>

#include "pipeline/base/error.hpp"

namespace scalestain {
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

}  // namespace

Database::Database(const std::string& path, int busy_timeout_ms) : path_(path) {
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
                Statement mode = prepare("PRAGMA journal_mode=WAL");
                mode.step();
                if (mode.column_text(0) != "wal") {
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

Database::~Database() {
    // Every Statement is finalized by its own destructor first (they cannot outlive a use of the
    // connection), so close_v2 only has to release the connection.
    if (db_) sqlite3_close_v2(db_);
}

Database::Database(Database&& other) noexcept : db_(std::exchange(other.db_, nullptr)), path_(std::move(other.path_)) {}

Database& Database::operator=(Database&& other) noexcept {
    if (this != &other) {
        if (db_) sqlite3_close_v2(db_);
        db_ = std::exchange(other.db_, nullptr);
        path_ = std::move(other.path_);
    }
    return *this;
}

void Database::exec(std::string_view sql) {
    const std::string text(sql);
    char* message = nullptr;
    const int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, &message);
    sqlite3_free(message);  // sqlite3_errmsg carries the same text
    if (rc != SQLITE_OK) throw_sqlite(db_, rc, "cannot run", text);
}

Statement Database::prepare(std::string_view sql) {
    sqlite3_stmt* stmt = nullptr;
    const int rc = sqlite3_prepare_v2(db_, sql.data(), int(sql.size()), &stmt, nullptr);
    if (rc != SQLITE_OK) throw_sqlite(db_, rc, "cannot prepare", sql);
    return Statement(db_, stmt, std::string(sql));
}

std::int64_t Database::last_insert_rowid() const noexcept { return sqlite3_last_insert_rowid(db_); }

int Database::changes() const noexcept { return sqlite3_changes(db_); }

Statement::Statement(Statement&& other) noexcept
    : db_(other.db_), stmt_(std::exchange(other.stmt_, nullptr)), sql_(std::move(other.sql_)) {}

Statement& Statement::operator=(Statement&& other) noexcept {
    if (this != &other) {
        sqlite3_finalize(stmt_);
        db_ = other.db_;
        stmt_ = std::exchange(other.stmt_, nullptr);
        sql_ = std::move(other.sql_);
    }
    return *this;
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

int Statement::parameter_index(const char* name) const {
    const int index = sqlite3_bind_parameter_index(stmt_, name);
    if (index == 0) {
        throw Error(ErrorCode::InvalidArgument, std::string("sqlite: no parameter ") + name + " in [" + sql_ + "]");
    }
    return index;
}

void Statement::check_bind(int rc, int index) const {
    if (rc != SQLITE_OK) throw_sqlite(db_, rc, "cannot bind parameter " + std::to_string(index) + " of", sql_);
}

Statement& Statement::bind(int index, std::int64_t value) {
    check_bind(sqlite3_bind_int64(stmt_, index, value), index);
    return *this;
}

Statement& Statement::bind(int index, double value) {
    check_bind(sqlite3_bind_double(stmt_, index, value), index);
    return *this;
}

Statement& Statement::bind(int index, std::string_view value) {
    check_bind(sqlite3_bind_text64(stmt_, index, value.data(), value.size(), SQLITE_TRANSIENT, SQLITE_UTF8), index);
    return *this;
}

Statement& Statement::bind(int index, std::optional<std::int64_t> value) {
    return value ? bind(index, *value) : bind_null(index);
}

Statement& Statement::bind_null(int index) {
    check_bind(sqlite3_bind_null(stmt_, index), index);
    return *this;
}

bool Statement::step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    // A failed step leaves the statement needing a reset before its next use.
    const std::string message = sqlite3_errmsg(db_);
    sqlite3_reset(stmt_);
    throw Error(code_for(rc), "sqlite: cannot run [" + sql_ + "]: " + message);
}

void Statement::run() {
    while (step()) {}
}

void Statement::reset() noexcept { sqlite3_reset(stmt_); }

std::int64_t Statement::column_int64(int column) const noexcept { return sqlite3_column_int64(stmt_, column); }

double Statement::column_double(int column) const noexcept { return sqlite3_column_double(stmt_, column); }

std::string Statement::column_text(int column) const {
    const auto* text = sqlite3_column_text(stmt_, column);
    if (!text) return {};
    return std::string(reinterpret_cast<const char*>(text), std::size_t(sqlite3_column_bytes(stmt_, column)));
}

bool Statement::column_is_null(int column) const noexcept { return sqlite3_column_type(stmt_, column) == SQLITE_NULL; }

std::optional<std::int64_t> Statement::column_optional_int64(int column) const noexcept {
    if (column_is_null(column)) return std::nullopt;
    return column_int64(column);
}

Transaction::Transaction(Database& db) : db_(db) { db_.exec("BEGIN IMMEDIATE"); }

Transaction::~Transaction() {
    if (done_) return;
    try {
        db_.exec("ROLLBACK");
    } catch (...) {
        // SQLite may already have rolled back on its own (after SQLITE_FULL, for example); nothing is
        // left to undo then, and a destructor must not throw.
    }
}

void Transaction::commit() {
    db_.exec("COMMIT");
    done_ = true;
}

}  // namespace scalestain
