// What a database backend implements behind database.hpp: a connection and the cursor of one statement.
// Errors are thrown as database.hpp describes. Used only by service/common's database files.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "service/common/database.hpp"

namespace scalestain::detail {

class Cursor {
public:
    virtual ~Cursor() = default;
    virtual void bind_int64(int index, std::int64_t value) = 0;
    virtual void bind_double(int index, double value) = 0;
    virtual void bind_text(int index, std::string_view value) = 0;
    virtual void bind_null(int index) = 0;
    virtual bool step() = 0;
    virtual void reset() noexcept = 0;
    virtual std::int64_t column_int64(int column) const noexcept = 0;
    virtual double column_double(int column) const noexcept = 0;
    virtual std::string column_text(int column) const = 0;
    virtual bool column_is_null(int column) const noexcept = 0;
    virtual const std::string& sql() const noexcept = 0;
};

class Connection {
public:
    virtual ~Connection() = default;
    virtual void exec(std::string_view sql) = 0;
    virtual std::unique_ptr<Cursor> prepare(std::string_view sql) = 0;
    virtual int changes() const noexcept = 0;
    virtual bool has_table(const std::string& name) = 0;
    virtual Dialect dialect() const noexcept = 0;
    virtual const std::string& name() const noexcept = 0;
    // The one write transaction at a time (database.hpp's Transaction).
    virtual void begin_write() = 0;
    virtual void commit() = 0;
    virtual void rollback() = 0;
};

std::unique_ptr<Connection> connect_sqlite(const std::string& path, int busy_timeout_ms);
std::unique_ptr<Connection> connect_postgres(const std::string& url, const std::string& password_file);

// SQLite's parameters (`?`, `?N`) as PostgreSQL's (`$N`), outside string literals, quoted names and
// comments; `count` receives the highest parameter number. A bare `?` is numbered as SQLite numbers it:
// one more than the highest number before it. Pure.
std::string postgres_placeholders(std::string_view sql, int& count);

}  // namespace scalestain::detail
