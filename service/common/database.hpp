// The daemon's one database interface: SQL text with positional parameters, run on one of two backends.
//   SQLite      an embedded file (the default: the index under storage.path)
//   PostgreSQL  a server reached through libpq (database.url)
// No ORM: callers write SQL that both backends take. Parameters are SQLite's: `?` (numbered in order) or
// `?N`; the PostgreSQL backend rewrites them to `$N`. Where the two dialects differ, the caller asks
// dialect(); the only such place today is the schema (index_db.cpp). Portable forms used instead of a
// dialect hook: INSERT ... ON CONFLICT DO NOTHING (not INSERT OR IGNORE), INSERT ... RETURNING id (not the
// last rowid), CASE instead of the two-argument max(), table-qualified columns in an upsert's SET.
//
// Every failure becomes a scalestain::Error naming the SQL and the backend's message:
//   storage full (SQLITE_FULL, PostgreSQL class 53)                              -> ResourceExhausted
//   not a database / corrupt (SQLITE_CORRUPT, _NOTADB; PostgreSQL XX001, XX002)   -> CorruptData
//   the storage or server failing under the database, not the statement's fault (SQLITE_BUSY, _LOCKED,
//   _READONLY, _IOERR, _CANTOPEN, _PERM; PostgreSQL: no connection, classes 08, 57, 40, 55P03, 25006)
//                                                                                 -> Unavailable
//   anything else (SQL errors, constraints)                                       -> Io
//
// Thread model: a Database is one connection. A Database and the Statements prepared from it must be used
// by one thread at a time (the classes built on it guard their connection with a mutex). Separate objects
// open separate connections; a Transaction is the one writer at a time (SQLite: the file's write lock;
// PostgreSQL: a transaction-scoped advisory lock), and readers outside a transaction run beside it.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace scalestain {

namespace detail {
class Connection;
class Cursor;
}  // namespace detail

enum class Dialect { Sqlite, Postgres };

class Statement;

class Database {
public:
    // Opens (creating if needed) the SQLite file at `path` with journal_mode=WAL, synchronous=FULL (a
    // committed transaction survives power loss, so an acknowledged instance is durable: NORMAL would only
    // guarantee that for the database's consistency, not for the last commits), foreign_keys=ON and a busy
    // timeout. Throws Error(Io) when the file cannot be opened, Error(CorruptData) when it is not a database.
    static Database open_sqlite(const std::string& path, int busy_timeout_ms = 10000);

    // Connects to the PostgreSQL server named by `url` (postgresql://USER@HOST:PORT/DB; libpq's
    // environment, PGPASSFILE and PGSSLMODE among it, applies). The password, when one is needed, is the
    // first line of `password_file` (empty: none, or libpq's own password file). Throws
    // Error(InvalidArgument) for a URL that carries a password or that libpq cannot parse, Error(Io) when
    // the password file cannot be read, Error(Unavailable) when the server cannot be reached or refuses
    // the connection.
    static Database open_postgres(const std::string& url, const std::string& password_file = {});

    ~Database();
    Database(Database&& other) noexcept;
    Database& operator=(Database&& other) noexcept;
    Database(const Database&) = delete;
    Database& operator=(const Database&) = delete;

    // Runs one or more statements that take no parameters and return no rows. Throws Error as above.
    void exec(std::string_view sql);
    // Compiles one statement (PostgreSQL: checked when it first runs). Throws Error on a syntax error or a
    // missing table.
    Statement prepare(std::string_view sql);

    // Rows changed by the last INSERT, UPDATE or DELETE run on this connection.
    int changes() const noexcept;
    // Whether a table of that name exists (in the connection's schema).
    bool has_table(const std::string& name);

    Dialect dialect() const noexcept;
    // The file's path or the server's URL, for messages.
    const std::string& name() const noexcept;

    // Transaction's work (see there).
    void begin_write();
    void commit();
    void rollback() noexcept;

private:
    explicit Database(std::unique_ptr<detail::Connection> connection) noexcept;
    std::unique_ptr<detail::Connection> connection_;
};

class Statement {
public:
    Statement(Statement&& other) noexcept;
    Statement& operator=(Statement&& other) noexcept;
    Statement(const Statement&) = delete;
    Statement& operator=(const Statement&) = delete;
    ~Statement();

    // Binders take a 1-based parameter index; they return *this so binds chain. An empty optional binds
    // NULL. Throw Error(Io) for an index the statement does not have.
    Statement& bind(int index, std::int64_t value);
    Statement& bind(int index, double value);
    Statement& bind(int index, std::string_view value);
    Statement& bind(int index, const char* value) { return bind(index, std::string_view(value)); }
    Statement& bind(int index, const std::string& value) { return bind(index, std::string_view(value)); }
    Statement& bind(int index, int value) { return bind(index, std::int64_t(value)); }
    Statement& bind(int index, std::optional<std::int64_t> value);
    Statement& bind_null(int index);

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

    const std::string& sql() const noexcept;

private:
    friend class Database;
    explicit Statement(std::unique_ptr<detail::Cursor> cursor) noexcept;
    std::unique_ptr<detail::Cursor> cursor_;
};

// Begins the one write transaction at a time on construction (SQLite: BEGIN IMMEDIATE, which takes the
// write lock at once, so two writers never deadlock upgrading a read lock; PostgreSQL: BEGIN and an
// advisory lock held to its end, the same one writer at a time across every connection); ROLLBACK on
// destruction unless commit() was called. Throws Error from the constructor when the lock cannot be had
// (SQLite: within the busy timeout), from commit() when the commit fails (the transaction is then rolled
// back).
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
