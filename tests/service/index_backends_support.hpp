// Runs a test suite on both index backends: `TEST_P(Suite, Name)` with Suite derived from
// test::IndexBackendTest and SCALESTAIN_ON_BOTH_BACKENDS(Suite) once; its tests are named Suite.Name/Sqlite
// and Suite.Name/Postgres. Each test has a fresh folder `dir` and, from index(), the location of a fresh
// index: the SQLite file in `dir`, or a new database on a PostgreSQL 15 server that this process starts
// (Debian's initdb and pg_ctl, as the `postgres` user since tests run as root, listening only on a unix
// socket in its own temporary folder) and stops when it ends. A server that cannot start fails the test.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "service/common/index_db.hpp"
#include "temp_dir.hpp"

namespace scalestain::test {

enum class Backend { Sqlite, Postgres };

class PostgresServer {
public:
    static constexpr const char* kBin = "/usr/lib/postgresql/15/bin";

    PostgresServer() {
        // The port only names the socket file in the server's own folder: no other server can hold it.
        run("chown postgres:postgres " + dir_.path());
        run_as_postgres(std::string(kBin) + "/initdb -D " + data() + " -A trust -U postgres -E UTF8 --locale=C" +
                        " --no-sync > " + dir_.file("initdb.log") + " 2>&1");
        run_as_postgres(std::string(kBin) + "/pg_ctl -D " + data() + " -l " + dir_.file("server.log") +
                        " -w -t 60 -o \"-k " + dir_.path() +
                        " -p 5432 -c listen_addresses='' -c fsync=off -c synchronous_commit=off"
                        " -c full_page_writes=off\" start > " +
                        dir_.file("pg_ctl.log") + " 2>&1");
        started_ = true;
    }
    ~PostgresServer() {
        if (started_) {
            std::system(("runuser -u postgres -- " + std::string(kBin) + "/pg_ctl -D " + data() +
                         " -m immediate -w stop > /dev/null 2>&1")
                            .c_str());
        }
    }
    PostgresServer(const PostgresServer&) = delete;
    PostgresServer& operator=(const PostgresServer&) = delete;

    // The URL of database `name` on this server.
    std::string url(const std::string& name) const {
        return "postgresql://postgres@/" + name + "?host=" + dir_.path() + "&port=5432";
    }

    // Creates an empty database and returns its URL.
    std::string create_database() {
        static std::atomic<int> counter{0};
        const std::string name = "scalestain_" + std::to_string(::getpid()) + "_" + std::to_string(counter++);
        Database::open_postgres(url("postgres")).exec("CREATE DATABASE " + name);
        return url(name);
    }

    // The one server of this test process, started by the first call.
    static PostgresServer& shared() {
        static PostgresServer server;
        return server;
    }

private:
    std::string data() const { return dir_.file("data"); }

    void run(const std::string& command) {
        if (std::system(command.c_str()) != 0) {
            std::string logs;
            for (const char* log : {"initdb.log", "pg_ctl.log", "server.log"}) {
                std::ifstream in(dir_.file(log));
                std::stringstream text;
                text << in.rdbuf();
                if (!text.str().empty()) logs += std::string("\n--- ") + log + "\n" + text.str();
            }
            throw std::runtime_error("PostgreSQL test server: `" + command + "` failed" + logs);
        }
    }
    void run_as_postgres(const std::string& command) { run("runuser -u postgres -- sh -c '" + escaped(command) + "'"); }
    static std::string escaped(const std::string& command) {
        std::string out;
        for (char c : command) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
        return out;
    }

    TempDir dir_;
    bool started_ = false;
};

inline const char* to_string(Backend backend) { return backend == Backend::Sqlite ? "Sqlite" : "Postgres"; }
// How GoogleTest prints a test's parameter.
inline void PrintTo(Backend backend, std::ostream* out) { *out << to_string(backend); }

class IndexBackendTest : public ::testing::TestWithParam<Backend> {
protected:
    // The index of a store at `root` (default: `dir`) on this test's backend; the same database for the
    // whole test.
    IndexLocation index(const std::string& root) {
        if (GetParam() == Backend::Sqlite) return IndexLocation(root);
        if (url_.empty()) url_ = PostgresServer::shared().create_database();
        return IndexLocation(root, DatabaseSettings{url_, ""});
    }
    IndexLocation index() { return index(dir.path()); }
    // The index of a store at `root` in a database of its own (SQLite: the file under `root`).
    IndexLocation fresh_index(const std::string& root) {
        if (GetParam() == Backend::Sqlite) return IndexLocation(root);
        return IndexLocation(root, DatabaseSettings{PostgresServer::shared().create_database(), ""});
    }

    TempDir dir;

private:
    std::string url_;
};

}  // namespace scalestain::test

#define SCALESTAIN_ON_BOTH_BACKENDS(Suite)                                                                      \
    INSTANTIATE_TEST_SUITE_P(                                                                                   \
        , Suite, ::testing::Values(::scalestain::test::Backend::Sqlite, ::scalestain::test::Backend::Postgres), \
        [](const auto& info) { return std::string(::scalestain::test::to_string(info.param)); })
