// A thin RAII layer over SQLite for the daemon's index. Every failure becomes a scalestain::Error naming the
// SQL and SQLite's message: SQLITE_FULL -> ResourceExhausted, SQLITE_CORRUPT/SQLITE_NOTADB -> CorruptData,
// the storage failing under the database (SQLITE_BUSY, _LOCKED, _READONLY, _IOERR, _CANTOPEN, _PERM) ->
// Unavailable, anything else (SQL errors, constraints) -> Io.
//
// Thread model: a Database is one connection. A Database and the Statements prepared from it must be used
// by one thread at a time (the classes built on it guard their connection with a mutex). Separate objects
// open separate connections to the same file; WAL lets readers run beside the one writer, and
// busy_timeout makes a writer wait for the write lock instead of failing at once.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

struct sqlite3;
struct sqlite3_stmt;

namespace scalestain {

class Statement;

class Database {
public:
    // Opens (creating if needed) the database file at `path` with journal_mode=WAL, synchronous=FULL
    // (a committed transaction survives power loss, so an acknowledged instance is durable: NORMAL would
    // only guarantee that for the database's consistency, not for the last commits), foreign_keys=ON and
    // a busy timeout. Throws Error(Io) when the file cannot be opened, Error(CorruptData) when it is not a
    // database.
    explicit Database(const std::string& path, int busy_timeout_ms = 10000);
    ~Database();
    Database(Database&& other) noexcept;
    Database& operator=(Database&& other) noexcept;
    Database(const Database&) = delete;
    Database& operator=(const Database&) = delete;

    // Runs one or more statements that return no rows. Throws Error as described above.
    void exec(std::string_view sql);
    // Compiles one statement. Throws Error on a syntax error or a missing table.
    Statement prepare(std::string_view sql);

    // Rowid of the last successful INSERT on this connection.
    std::int64_t last_insert_rowid() const noexcept;
    // Rows changed by the last INSERT, UPDATE or DELETE on this connection.
    int changes() const noexcept;

    const std::string& path() const noexcept { return path_; }
    sqlite3* handle() const noexcept { return db_; }

private:
    sqlite3* db_ = nullptr;
    std::string path_;
};

class Statement {
public:
    Statement(Statement&& other) noexcept;
    Statement& operator=(Statement&& other) noexcept;
    Statement(const Statement&) = delete;
    Statement& operator=(const Statement&) = delete;
    ~Statement();

    // Binders take a 1-based parameter index or a name with its prefix (":uid"); they return *this so
    // binds chain. An empty optional binds NULL. Throw Error(InvalidArgument) for an unknown name,
    // Error(Io) otherwise.
    Statement& bind(int index, std::int64_t value);
    Statement& bind(int index, double value);
    Statement& bind(int index, std::string_view value);
    Statement& bind(int index, const char* value) { return bind(index, std::string_view(value)); }
    Statement& bind(int index, const std::string& value) { return bind(index, std::string_view(value)); }
    Statement& bind(int index, int value) { return bind(index, std::int64_t(value)); }
    Statement& bind(int index, std::optional<std::int64_t> value);
    Statement& bind_null(int index);
    template <typename T>
    Statement& bind(const char* name, T&& value) {
        return bind(parameter_index(name), std::forward<T>(value));
    }

    // Advances to the next row. Returns true when a row is available, false when the statement is done.
    // Throws Error as described in the header comment (a constraint violation is Error(Io)).
    bool step();
    // Steps until done; for statements that return no rows.
    void run();
    // Makes the statement ready to run again; bindings are kept.
    void reset() noexcept;

    // Column getters for the current row (0-based). NULL reads as 0, 0.0 or "".
    std::int64_t column_int64(int column) const noexcept;
    double column_double(int column) const noexcept;
    std::string column_text(int column) const;
    bool column_is_null(int column) const noexcept;
    std::optional<std::int64_t> column_optional_int64(int column) const noexcept;

    const std::string& sql() const noexcept { return sql_; }

private:
    friend class Database;
    Statement(sqlite3* db, sqlite3_stmt* stmt, std::string sql) noexcept : db_(db), stmt_(stmt), sql_(std::move(sql)) {}
    int parameter_index(const char* name) const;
    void check_bind(int rc, int index) const;

    sqlite3* db_ = nullptr;
    sqlite3_stmt* stmt_ = nullptr;
    std::string sql_;
};

// BEGIN IMMEDIATE on construction (takes the write lock at once, so two writers never deadlock upgrading a
// read lock); ROLLBACK on destruction unless commit() was called. Throws Error from the constructor when
// the lock cannot be had within the busy timeout, from commit() when the commit fails (the transaction is
// then rolled back).
class Transaction {
public:
    explicit Transaction(Database& db);
    ~Transaction();
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;

    void commit();

private:
    Database& db_;
    bool done_ = false;
};

}  // namespace scalestain
