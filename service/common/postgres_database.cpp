// The PostgreSQL backend of database.hpp, over libpq. A statement runs when it is first stepped
// (PQexecParams, parameters in text form with their types); its rows are then read from the result. A
// connection lost between transactions is re-established by the next statement; one lost inside a
// transaction fails that transaction (Unavailable), which its caller rolls back.
#include <libpq-fe.h>

#include <charconv>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <utility>
#include <vector>

#include "pipeline/base/error.hpp"
#include "service/common/detail/database_backend.hpp"

namespace scalestain::detail {
namespace {

// libpq's type OIDs (pg_type.dat), for the parameters' types.
constexpr Oid kInt8 = 20;
constexpr Oid kText = 25;
constexpr Oid kFloat8 = 701;

// Every writer takes this transaction-scoped advisory lock ("scalestain" in hex-speak), so write
// transactions run one at a time across all connections, as SQLite's write lock makes them.
constexpr const char* kWriteLock = "SELECT pg_advisory_xact_lock(1935894899)";

// Set on every (re)connection: a writer waiting for the lock gives up as SQLite's busy timeout does, and
// libpq's notices (e.g. "relation already exists, skipping") stay out of the daemon's log.
constexpr const char* kSessionSetup = "SET lock_timeout = 10000; SET client_min_messages = warning";

ErrorCode code_for(const char* sqlstate) noexcept {
    if (!sqlstate) return ErrorCode::Unavailable;  // no answer from the server: the connection failed
    const std::string_view state(sqlstate);
    const std::string_view cls = state.substr(0, 2);
    if (state == "53300") return ErrorCode::Unavailable;  // too many connections: try again later
    if (cls == "53") return ErrorCode::ResourceExhausted;
    if (state == "XX001" || state == "XX002") return ErrorCode::CorruptData;
    // Not the statement's fault: the same one may succeed once the server takes work again.
    if (cls == "08" || cls == "57" || cls == "40" || cls == "58" || state == "55P03" || state == "25006") {
        return ErrorCode::Unavailable;
    }
    return ErrorCode::Io;
}

// libpq's messages span lines ("...failed: reason\n\tIs the server running...?\n"): one line for the log.
std::string trimmed(std::string_view text) {
    std::string out;
    for (char c : text) {
        const bool space = c == '\n' || c == '\r' || c == '\t' || c == ' ';
        if (space && (out.empty() || out.back() == ' ')) continue;
        out += space ? ' ' : c;
    }
    while (!out.empty() && out.back() == ' ') out.pop_back();
    return out;
}

std::string read_password(const std::string& password_file) {
    std::ifstream in(password_file);
    std::string line;
    if (!in || !std::getline(in, line)) {
        throw Error(ErrorCode::Io, "postgresql: cannot read the password file " + password_file);
    }
    if (!line.empty() && line.back() == '\r') line.pop_back();  // written on Windows
    return line;
}

// Refuses a URL libpq cannot parse or one that carries a password (it would be seen in the configuration,
// the process list of tools and the logs).
void check_url(const std::string& url) {
    char* message = nullptr;
    PQconninfoOption* options = PQconninfoParse(url.c_str(), &message);
    if (!options) {
        const std::string reason = message ? trimmed(message) : "out of memory";
        PQfreemem(message);
        throw Error(ErrorCode::InvalidArgument, "database.url " + url + " is not a PostgreSQL URL: " + reason);
    }
    bool has_password = false;
    for (const PQconninfoOption* o = options; o->keyword; ++o) {
        if (std::string_view(o->keyword) == "password" && o->val && *o->val) has_password = true;
    }
    PQconninfoFree(options);
    if (has_password) {
        throw Error(ErrorCode::InvalidArgument,
                    "database.url must not carry a password: put it in database.password_file");
    }
}

class PgConnection;

class PgCursor final : public Cursor {
public:
    PgCursor(PgConnection& connection, std::string sql);
    ~PgCursor() override { PQclear(result_); }

    void bind_int64(int index, std::int64_t value) override { set(index, std::to_string(value), kInt8); }
    void bind_double(int index, double value) override {
        char text[32];
        const auto end = std::to_chars(text, text + sizeof text, value).ptr;  // shortest exact form
        set(index, std::string(text, end), kFloat8);
    }
    void bind_text(int index, std::string_view value) override { set(index, std::string(value), kText); }
    void bind_null(int index) override { set(index, std::nullopt, 0); }

    bool step() override;
    void reset() noexcept override {
        PQclear(result_);
        result_ = nullptr;
        row_ = -1;
    }

    std::int64_t column_int64(int column) const noexcept override {
        return std::strtoll(PQgetvalue(result_, row_, column), nullptr, 10);
    }
    double column_double(int column) const noexcept override {
        return std::strtod(PQgetvalue(result_, row_, column), nullptr);
    }
    std::string column_text(int column) const override {
        return std::string(PQgetvalue(result_, row_, column), std::size_t(PQgetlength(result_, row_, column)));
    }
    bool column_is_null(int column) const noexcept override { return PQgetisnull(result_, row_, column) == 1; }
    const std::string& sql() const noexcept override { return sql_; }

private:
    void set(int index, std::optional<std::string> value, Oid type) {
        if (index < 1 || index > int(values_.size())) {
            throw Error(ErrorCode::Io, "postgresql: cannot bind parameter " + std::to_string(index) + " of [" + sql_ +
                                           "]: it has " + std::to_string(values_.size()));
        }
        values_[std::size_t(index - 1)] = std::move(value);
        types_[std::size_t(index - 1)] = type;
    }

    PgConnection& connection_;
    std::string sql_;     // as the caller wrote it, for messages
    std::string server_;  // with PostgreSQL's placeholders
    std::vector<std::optional<std::string>> values_;
    std::vector<Oid> types_;
    PGresult* result_ = nullptr;
    int row_ = -1;
};

class PgConnection final : public Connection {
public:
    PgConnection(const std::string& url, const std::string& password_file) : url_(url) {
        check_url(url);
        if (!password_file.empty()) password_ = read_password(password_file);
        std::vector<const char*> keys = {"connect_timeout", "application_name", "dbname"};
        std::vector<const char*> values = {"10", "scalestaind", url.c_str()};
        if (!password_.empty()) {
            keys.push_back("password");
            values.push_back(password_.c_str());
        }
        keys.push_back(nullptr);
        values.push_back(nullptr);
        // expand_dbname: the URL's parts override the defaults before it.
        conn_ = PQconnectdbParams(keys.data(), values.data(), 1);
        if (PQstatus(conn_) != CONNECTION_OK) {
            const std::string reason = trimmed(PQerrorMessage(conn_));
            PQfinish(conn_);
            conn_ = nullptr;
            throw Error(ErrorCode::Unavailable, "postgresql: cannot connect to " + url + ": " + reason);
        }
        PQsetNoticeProcessor(
            conn_, [](void*, const char*) {}, nullptr);
        exec(kSessionSetup);
    }
    ~PgConnection() override { PQfinish(conn_); }

    void exec(std::string_view sql) override {
        const std::string text(sql);
        PGresult* result = PQexec(checked_connection(), text.c_str());
        check(result, text);
        PQclear(result);
    }

    std::unique_ptr<Cursor> prepare(std::string_view sql) override {
        return std::make_unique<PgCursor>(*this, std::string(sql));
    }

    int changes() const noexcept override { return changes_; }

    bool has_table(const std::string& name) override {
        PgCursor exists(*this,
                        "SELECT count(*) FROM pg_catalog.pg_tables WHERE schemaname = current_schema()"
                        " AND tablename = ?");
        exists.bind_text(1, name);
        return exists.step() && exists.column_int64(0) > 0;
    }

    Dialect dialect() const noexcept override { return Dialect::Postgres; }
    const std::string& name() const noexcept override { return url_; }

    void begin_write() override {
        exec("BEGIN");
        in_transaction_ = true;
        try {
            exec(kWriteLock);
        } catch (...) {
            rollback_quietly();
            throw;
        }
    }

    void commit() override {
        PGresult* result = PQexec(checked_connection(), "COMMIT");
        // A transaction that met an error answers COMMIT with ROLLBACK and no error of its own.
        const bool rolled_back =
            PQresultStatus(result) == PGRES_COMMAND_OK && std::string_view(PQcmdStatus(result)) == "ROLLBACK";
        in_transaction_ = false;
        check(result, "COMMIT");
        PQclear(result);
        if (rolled_back) throw Error(ErrorCode::Io, "postgresql: the transaction failed and was rolled back");
    }

    void rollback() override {
        in_transaction_ = false;
        if (PQstatus(conn_) != CONNECTION_OK) return;  // the server ended the transaction with the connection
        exec("ROLLBACK");
    }

    // Runs a statement with parameters; the result is the caller's.
    PGresult* run(const std::string& sql, const std::string& text,
                  const std::vector<std::optional<std::string>>& values, const std::vector<Oid>& types) {
        std::vector<const char*> pointers;
        pointers.reserve(values.size());
        for (const auto& v : values) pointers.push_back(v ? v->c_str() : nullptr);
        PGresult* result = PQexecParams(checked_connection(), text.c_str(), int(values.size()), types.data(),
                                        pointers.data(), nullptr, nullptr, 0);
        check(result, sql);
        const char* tuples = PQcmdTuples(result);
        changes_ = (tuples && *tuples) ? std::atoi(tuples) : 0;
        return result;
    }

private:
    // The connection, re-established when it was lost outside a transaction.
    PGconn* checked_connection() {
        if (PQstatus(conn_) == CONNECTION_OK) return conn_;
        if (in_transaction_) {
            throw Error(ErrorCode::Unavailable, "postgresql: the connection to " + url_ + " was lost in a transaction");
        }
        PQreset(conn_);
        if (PQstatus(conn_) != CONNECTION_OK) {
            throw Error(ErrorCode::Unavailable,
                        "postgresql: cannot reconnect to " + url_ + ": " + trimmed(PQerrorMessage(conn_)));
        }
        PGresult* setup = PQexec(conn_, kSessionSetup);
        check(setup, kSessionSetup);
        PQclear(setup);
        return conn_;
    }

    // Throws (and frees the result) unless it is a success.
    void check(PGresult* result, std::string_view sql) {
        const ExecStatusType status = PQresultStatus(result);
        if (result && (status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK)) return;
        const char* sqlstate = result ? PQresultErrorField(result, PG_DIAG_SQLSTATE) : nullptr;
        const ErrorCode code = code_for(sqlstate);
        std::string message = "postgresql: cannot run [" + std::string(sql) + "]: ";
        message += trimmed(result ? PQresultErrorMessage(result) : PQerrorMessage(conn_));
        if (message.back() == ' ') message += trimmed(PQerrorMessage(conn_));
        PQclear(result);
        throw Error(code, message);
    }

    void rollback_quietly() noexcept {
        try {
            rollback();
        } catch (...) {
            // The original failure is the one to report.
        }
    }

    std::string url_;
    std::string password_;
    PGconn* conn_ = nullptr;
    int changes_ = 0;
    bool in_transaction_ = false;
};

PgCursor::PgCursor(PgConnection& connection, std::string sql) : connection_(connection), sql_(std::move(sql)) {
    int count = 0;
    server_ = postgres_placeholders(sql_, count);
    values_.resize(std::size_t(count));
    types_.resize(std::size_t(count), 0);
}

bool PgCursor::step() {
    if (!result_) result_ = connection_.run(sql_, server_, values_, types_);
    return ++row_ < PQntuples(result_);
}

}  // namespace

std::string postgres_placeholders(std::string_view sql, int& count) {
    std::string out;
    out.reserve(sql.size() + 8);
    int largest = 0;
    for (std::size_t i = 0; i < sql.size(); ++i) {
        const char c = sql[i];
        if (c == '\'' || c == '"') {  // a literal or quoted name, copied through to its closing quote
            const std::size_t end = sql.find(c, i + 1);
            const std::size_t stop = end == std::string_view::npos ? sql.size() : end + 1;
            out.append(sql.substr(i, stop - i));
            i = stop - 1;
        } else if (c == '-' && i + 1 < sql.size() && sql[i + 1] == '-') {  // a comment, to the line's end
            const std::size_t end = sql.find('\n', i);
            const std::size_t stop = end == std::string_view::npos ? sql.size() : end;
            out.append(sql.substr(i, stop - i));
            i = stop - 1;
        } else if (c == '?') {
            std::size_t j = i + 1;
            while (j < sql.size() && sql[j] >= '0' && sql[j] <= '9') ++j;
            int number = 0;
            if (j > i + 1) {
                std::from_chars(sql.data() + i + 1, sql.data() + j, number);
                largest = std::max(largest, number);
            } else {
                number = ++largest;
            }
            out += '$';
            out += std::to_string(number);
            i = j - 1;
        } else {
            out += c;
        }
    }
    count = largest;
    return out;
}

std::unique_ptr<Connection> connect_postgres(const std::string& url, const std::string& password_file) {
    return std::make_unique<PgConnection>(url, password_file);
}

}  // namespace scalestain::detail
