#include "service/common/database.hpp"

#include <utility>

#include "service/common/detail/database_backend.hpp"

namespace scalestain {

Database::Database(std::unique_ptr<detail::Connection> connection) noexcept : connection_(std::move(connection)) {}

Database Database::open_sqlite(const std::string& path, int busy_timeout_ms) {
    return Database(detail::connect_sqlite(path, busy_timeout_ms));
}

Database Database::open_postgres(const std::string& url, const std::string& password_file) {
    return Database(detail::connect_postgres(url, password_file));
}

Database::~Database() = default;
Database::Database(Database&& other) noexcept = default;
Database& Database::operator=(Database&& other) noexcept = default;

void Database::exec(std::string_view sql) { connection_->exec(sql); }

Statement Database::prepare(std::string_view sql) { return Statement(connection_->prepare(sql)); }

int Database::changes() const noexcept { return connection_->changes(); }

bool Database::has_table(const std::string& name) { return connection_->has_table(name); }

Dialect Database::dialect() const noexcept { return connection_->dialect(); }

const std::string& Database::name() const noexcept { return connection_->name(); }

void Database::begin_write() { connection_->begin_write(); }

void Database::commit() { connection_->commit(); }

void Database::rollback() noexcept {
    try {
        connection_->rollback();
    } catch (...) {
        // SQLite may already have rolled back on its own (after SQLITE_FULL, for example), a lost
        // PostgreSQL connection took its transaction with it: nothing is left to undo then.
    }
}

Statement::Statement(std::unique_ptr<detail::Cursor> cursor) noexcept : cursor_(std::move(cursor)) {}
Statement::Statement(Statement&& other) noexcept = default;
Statement& Statement::operator=(Statement&& other) noexcept = default;
Statement::~Statement() = default;

Statement& Statement::bind(int index, std::int64_t value) {
    cursor_->bind_int64(index, value);
    return *this;
}

Statement& Statement::bind(int index, double value) {
    cursor_->bind_double(index, value);
    return *this;
}

Statement& Statement::bind(int index, std::string_view value) {
    cursor_->bind_text(index, value);
    return *this;
}

Statement& Statement::bind(int index, std::optional<std::int64_t> value) {
    return value ? bind(index, *value) : bind_null(index);
}

Statement& Statement::bind_null(int index) {
    cursor_->bind_null(index);
    return *this;
}

bool Statement::step() { return cursor_->step(); }

void Statement::run() {
    while (step()) {}
}

void Statement::reset() noexcept { cursor_->reset(); }

std::int64_t Statement::column_int64(int column) const noexcept { return cursor_->column_int64(column); }

double Statement::column_double(int column) const noexcept { return cursor_->column_double(column); }

std::string Statement::column_text(int column) const { return cursor_->column_text(column); }

bool Statement::column_is_null(int column) const noexcept { return cursor_->column_is_null(column); }

std::optional<std::int64_t> Statement::column_optional_int64(int column) const noexcept {
    if (column_is_null(column)) return std::nullopt;
    return column_int64(column);
}

const std::string& Statement::sql() const noexcept { return cursor_->sql(); }

Transaction::Transaction(Database& db) : db_(db) { db_.begin_write(); }

Transaction::~Transaction() {
    if (!done_) db_.rollback();
}

void Transaction::commit() {
    db_.commit();
    done_ = true;
}

}  // namespace scalestain
