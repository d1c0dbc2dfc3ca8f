// The daemon's configuration: a TOML file (deploy/scalestaind.toml documents every key) plus `--set
// KEY=VALUE` overrides. Every key has a default (its member initialiser here), so no file at all is a valid
// configuration; the keys are declared once, in config.cpp's schema. Components
// take the plain values they need in their constructors, never this struct, so they stay testable alone.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/base/tls_settings.hpp"
#include "service/common/index_db.hpp"
#include "service/common/log.hpp"
#include "service/dimse/dicom_config.hpp"
#include "service/forward/destination.hpp"
#include "service/jobs/processing_config.hpp"

namespace scalestain {

struct HttpConfig {
    std::string bind = "127.0.0.1";
    int port = 8080;                        // 0: an ephemeral port, logged as event=http_listening
    std::vector<std::string> cors_origins;  // DICOMweb CORS: allowed origins, "*" any; empty: none
    // Peers whose X-Forwarded-For/-Proto/-Host are believed (addresses or CIDR ranges); empty: none is.
    std::vector<std::string> trusted_proxies;
    // The URL clients reach the daemon's root at ("https://pacs.example.org/scalestain"), the base of the
    // URLs in DICOMweb answers and of the job API's viewer_url; empty: from the request (forwarded.hpp).
    std::string public_url;
    std::uint64_t max_stow_bytes = 2ull << 30;  // body limit of DICOMweb STOW-RS requests (2 GiB)
    int max_frames_per_request = 256;           // frames one WADO-RS frames request may list (413 above)
    int max_concurrent_per_client = 8;          // frames, bulk data, rendered requests of one client at once
    // The bundled browser viewer, served under /viewer/; the default is where this build's
    // deploy/install-deps.sh bundles it (service/viewer/dist of the source tree).
    std::string viewer_directory = SCALESTAIN_VIEWER_DIRECTORY;
    // Bearer tokens (service/common/access_tokens.hpp); empty: HTTP unauthenticated, warned at start-up.
    std::string tokens_file;
    // [http.tls]: with a certificate the port speaks HTTPS only.
    TlsSettings tls;

    bool operator==(const HttpConfig&) const = default;
};

struct StorageConfig {
    std::string path = "/var/lib/scalestain";
    std::uint64_t min_free_bytes = std::uint64_t(1) << 30;  // stores are refused below this

    bool operator==(const StorageConfig&) const = default;
};

// This daemon's name among the nodes of one database (logs, /metrics); empty: the host name.
struct NodeConfig {
    std::string name;

    bool operator==(const NodeConfig&) const = default;
};

struct JobsConfig {
    int stable_seconds = 30;  // a series is converted once no instance arrived for this long
    int workers = 1;          // series converted at once
    int threads_per_job = 0;  // 0: one per core
    int max_attempts = 3;     // failures of a conversion before its job is failed
    // Runs of one job cut short by the daemon's end (kill -9, crash) before the job is failed: the bound
    // that stops a slide which crashes the process from looping forever (see JobQueue).
    int max_interruptions = 5;
    // A series whose pyramid visibly lacks levels waits this much longer after its last instance before it
    // is converted anyway (0: converted at once).
    int incomplete_grace_seconds = 300;
    // A pause after every strip of a conversion (0..60000 ms; 0: none): a throttle on a machine shared
    // with other work, and a way for fault tests to have a job certainly running when they strike.
    int strip_delay_ms = 0;
    // A job that meets a storage fault (read-only or full storage, failing index) spends no attempt: it is
    // retried after fault_retry_initial_seconds, twice as long after each further fault, at most
    // fault_retry_max_seconds apart (service/jobs/storage_faults.hpp).
    int fault_retry_initial_seconds = 5;
    int fault_retry_max_seconds = 300;

    bool operator==(const JobsConfig&) const = default;
};

struct OutboxConfig {
    int retry_initial_seconds = 30;  // first retry delay, doubled after each failure
    int retry_max_seconds = 3600;
    int max_attempts = 10;  // an entry ends failed after this many transient failures; 0: retry forever

    bool operator==(const OutboxConfig&) const = default;
};

struct LogConfig {
    LogLevel level = LogLevel::Info;
    LogFormat format = LogFormat::Logfmt;

    bool operator==(const LogConfig&) const = default;
};

struct AuditConfig {
    std::string path;  // the audit file; empty: audit lines go to the normal log

    bool operator==(const AuditConfig&) const = default;
};

struct Config {
    DicomConfig dicom;
    HttpConfig http;
    StorageConfig storage;
    DatabaseSettings database;  // the index: SQLite under storage.path unless database.url is set
    NodeConfig node;
    JobsConfig jobs;
    ProcessingConfig processing;
    std::map<std::string, Destination> destinations;  // by name (the TOML table name)
    OutboxConfig outbox;
    LogConfig log;
    AuditConfig audit;

    bool operator==(const Config&) const = default;
};

// Reads `path` (empty: no file, all defaults), then applies `overrides`, each "dotted.key=VALUE" with VALUE
// read as a TOML value (42, true, "text", ["A","B"], {host="h"}) or, when it is not valid TOML, as a plain
// string (so --set destinations.pacs.host=10.0.0.5 works unquoted). Overrides win over the file.
// Throws Error(InvalidArgument) with one line naming the key and where it came from (file:line or
// --set ...) for: a missing or unparsable file, an unknown key, a value of the wrong type or out of range
// (ports 0..65535, destination ports 1..65535, counts >= 1), an unknown stain preset or channel, codec,
// log level or format, a destination without ae_title or host, a rule without an action.
Config load_config(const std::string& path, const std::vector<std::string>& overrides = {});

// The configuration as a TOML document that load_config reads back to an equal Config (--print-config).
std::string to_toml(const Config& config);

// One key of the configuration schema (service/daemon/config.cpp). "destinations.NAME.host" is a key of each
// named table, "processing.rules[].stain" one of each array entry.
struct ConfigKey {
    std::string path;
    std::string type;          // "integer", "string", "table", ...
    std::string default_toml;  // the default as TOML ("11112", "\"H-DAB\"", "[]"); empty: none (a table)
    std::string allowed;       // "0..65535", ">= 1"; empty: the description says
    std::string description;
    bool build_default = false;  // the default depends on the build (a folder of the source tree)
};

// Every key, in the order of the schema, tables before their keys.
std::vector<ConfigKey> config_keys();
// config_keys() as text (--print-schema): one key a line, KEY TYPE DEFAULT ALLOWED DESCRIPTION tab-separated.
std::string config_schema_text();

}  // namespace scalestain
