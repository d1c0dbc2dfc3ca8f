#include "service/daemon/config.hpp"

#include <limits>
#include <sstream>

#include "dicom/net/transfer_syntax_plan.hpp"
#include "pipeline/base/error.hpp"
#include "service/daemon/config_checks.hpp"
#include "service/daemon/config_schema.hpp"

namespace scalestain {

namespace {

using namespace config_schema;
using namespace config_checks;

constexpr long long kMaxCount = 1'000'000;
constexpr long long kMaxSeconds = 365LL * 24 * 3600;
constexpr long long kMaxBytes = std::numeric_limits<long long>::max();

GateKind gate_kind_from_string(std::string_view name) {
    const std::optional<GateKind> kind = parse_gate_kind(name);
    if (!kind)
        throw Error(ErrorCode::InvalidArgument, "must be \"median\" or \"none\", got \"" + std::string(name) + "\"");
    return *kind;
}

// A frame codec the daemon can deliver. `scalestain convert --codec htj2k` writes HTJ2K, but DCMTK 3.6.7's
// DIMSE layer refuses every message on an HTJ2K presentation context, so the daemon could not send its maps.
FrameCodec daemon_codec_from_string(std::string_view name) {
    const FrameCodec codec = frame_codec_from_string(name);
    if (codec == FrameCodec::Htj2kLossless)
        throw Error(ErrorCode::InvalidArgument,
                    "htj2k is for `scalestain convert`: DCMTK 3.6.7 cannot send HTJ2K over DIMSE (use j2k, rle, "
                    "jpegls, uncompressed or jpeg)");
    return codec;
}

// The configuration schema: one Schema per TOML table, its keys in reading order (a check sees the keys
// above it). To add a key: give its struct (config.hpp or the component's *_config.hpp) the field with its
// default as member initialiser, add one entry here (Keys<T>::integer/number/boolean/text/strings/choice,
// or custom for a value that is no plain field, with a one-line description), and document it in
// deploy/scalestaind.toml with the default as its value. Reading, --print-config and --print-schema follow
// from the entry; integration.test_deploy_files fails until the file has the key (and its default).
// root_schema(), at the end, lists the tables of the document.

// The keys a listener's [*.tls] table and a TLS destination share.
const Schema<TlsSettings>& tls_keys() {
    using K = Keys<TlsSettings>;
    static const Schema<TlsSettings> schema = {
        K::text("certificate", &TlsSettings::certificate, "PEM certificate (chain) presented to peers; empty: no TLS"),
        K::text("private_key", &TlsSettings::private_key, "PEM private key of certificate, unencrypted"),
        K::text("trusted_certificates", &TlsSettings::trusted_certificates,
                "PEM file or c_rehash'ed folder of the CAs whose certificates peers are verified against"),
        K::choice(
            "profile", &TlsSettings::profile, tls_profile_from_string, [](TlsProfile p) { return to_string(p); },
            "BCP 195 profile: bcp195, bcp195-nd or bcp195-ex"),
    };
    return schema;
}

const Schema<TlsSettings>& listener_tls() {
    using K = Keys<TlsSettings>;
    static const Schema<TlsSettings> schema = [] {
        Schema<TlsSettings> s = tls_keys();
        s.push_back(K::boolean("require_client_certificate", &TlsSettings::require_client_certificate,
                               "refuse clients without a certificate signed by trusted_certificates"));
        s.push_back(K::checks([](const Section& sec, TlsSettings& t) { check_tls(sec, t, true); }));
        return s;
    }();
    return schema;
}

const Schema<DicomConfig>& dicom_schema() {
    using K = Keys<DicomConfig>;
    static const Schema<DicomConfig> schema = {
        K::text("ae_title", &DicomConfig::ae_title, "our AE title, the one PACS and scanners call", ae_title_problem),
        K::text("bind", &DicomConfig::bind, "IPv4 address the DICOM listener binds; 0.0.0.0: every interface",
                ipv4_problem),
        K::integer("port", &DicomConfig::port, 0, 65535, "TCP port of the DICOM listener; 0 picks a free port"),
        K::integer("max_associations", &DicomConfig::max_associations, 1, 1000,
                   "associations served at once; one beyond them is rejected"),
        K::strings("allowed_calling_aes", &DicomConfig::allowed_calling_aes,
                   "calling AE titles allowed to associate; empty: any", ae_title_problem),
        K::integer("timeout_seconds", &DicomConfig::timeout_seconds, 1, 3600,
                   "ACSE and DIMSE timeout: a peer silent this long is disconnected"),
        K::integer("association_timeout_seconds", &DicomConfig::association_timeout_seconds, 1, 3600,
                   "a connection without its whole A-ASSOCIATE-RQ after this long is closed"),
        K::table("tls", &DicomConfig::tls, listener_tls(), "DICOM TLS; with a certificate the port speaks TLS only"),
    };
    return schema;
}

const Schema<HttpConfig>& http_schema() {
    using K = Keys<HttpConfig>;
    static const Schema<HttpConfig> schema = {
        K::text("bind", &HttpConfig::bind, "address of the HTTP endpoint (health, metrics, jobs, DICOMweb)",
                non_empty("an IP address")),
        K::integer("port", &HttpConfig::port, 0, 65535, "HTTP port; 0 picks a free port"),
        K::strings("cors_origins", &HttpConfig::cors_origins,
                   "DICOMweb CORS: Origin values allowed, \"*\" any; empty: none", non_empty("origins")),
        K::strings("trusted_proxies", &HttpConfig::trusted_proxies,
                   "proxies (addresses, CIDR ranges) whose X-Forwarded-* headers are believed; empty: none",
                   address_range_problem),
        K::text("public_url", &HttpConfig::public_url,
                "URL clients reach the daemon's root at, the base of answers' URLs; empty: from the request",
                public_url_problem),
        K::integer("max_stow_bytes", &HttpConfig::max_stow_bytes, 1, kMaxBytes, "largest STOW-RS request body, bytes"),
        K::integer("max_frames_per_request", &HttpConfig::max_frames_per_request, 1, 100000,
                   "frames one WADO-RS frames request may list (413 above)"),
        K::integer("max_concurrent_per_client", &HttpConfig::max_concurrent_per_client, 1, 1000,
                   "frames, bulk data and rendered requests of one client at once (503 above)"),
        [] {
            Key<HttpConfig> k = K::text("viewer_directory", &HttpConfig::viewer_directory,
                                        "the bundled viewer's files, served at /viewer/", non_empty("a folder"));
            k.build_default = true;
            return k;
        }(),
        K::text("tokens_file", &HttpConfig::tokens_file, "bearer tokens file; empty: no authentication"),
        K::table("tls", &HttpConfig::tls, listener_tls(), "HTTPS; with a certificate the port speaks HTTPS only"),
        // A verified client certificate grants nothing by itself: its subject's line gives it a name and a role.
        K::checks([](const Section& s, HttpConfig& c) {
            if (!c.tls.trusted_certificates.empty() && c.tokens_file.empty())
                fail(s.origin(), s.key("tokens_file"), s.at("tokens_file"),
                     "missing (client certificates of http.tls.trusted_certificates get their name and role there)");
        }),
    };
    return schema;
}

const Schema<StorageConfig>& storage_schema() {
    using K = Keys<StorageConfig>;
    static const Schema<StorageConfig> schema = {
        K::text("path", &StorageConfig::path, "folder of the instances and the index", non_empty("a folder")),
        K::integer("min_free_bytes", &StorageConfig::min_free_bytes, 0, kMaxBytes,
                   "stores are refused below this much free space, bytes"),
    };
    return schema;
}

// A PostgreSQL URL or nothing. The password stays out of it (database.password_file): the URL is logged, and
// a configuration or command line is no place for a secret.
std::string database_url_problem(const std::string& url) {
    if (url.empty()) return {};
    if (!url.starts_with("postgresql://") && !url.starts_with("postgres://"))
        return "must be empty (SQLite under storage.path) or a postgresql://USER@HOST:PORT/DB URL";
    const std::string_view rest = std::string_view(url).substr(url.find("://") + 3);
    const std::string_view authority = rest.substr(0, rest.find_first_of("/?"));
    const std::size_t at = authority.rfind('@');
    if ((at != std::string_view::npos && authority.substr(0, at).find(':') != std::string_view::npos) ||
        url.find("password=") != std::string::npos)
        return "must not carry a password: put it in database.password_file";
    return {};
}

const Schema<DatabaseSettings>& database_schema() {
    using K = Keys<DatabaseSettings>;
    static const Schema<DatabaseSettings> schema = {
        K::text("url", &DatabaseSettings::url,
                "postgresql://USER@HOST:PORT/DB of the index; empty: SQLite under storage.path", database_url_problem),
        K::text("password_file", &DatabaseSettings::password_file,
                "file whose first line is the PostgreSQL password; empty: none or libpq's PGPASSFILE"),
    };
    return schema;
}

const Schema<NodeConfig>& node_schema() {
    using K = Keys<NodeConfig>;
    static const Schema<NodeConfig> schema = {
        K::text("name", &NodeConfig::name, "this node's name in logs and metrics; empty: the host name"),
    };
    return schema;
}

const Schema<JobsConfig>& jobs_schema() {
    using K = Keys<JobsConfig>;
    static const Schema<JobsConfig> schema = {
        K::integer("stable_seconds", &JobsConfig::stable_seconds, 0, kMaxSeconds,
                   "a series is converted once no instance arrived for this long"),
        K::integer("workers", &JobsConfig::workers, 1, 1024, "series converted at once"),
        K::integer("threads_per_job", &JobsConfig::threads_per_job, 0, 1024,
                   "pixel threads per conversion; 0: one per core"),
        K::integer("max_attempts", &JobsConfig::max_attempts, 1, 1000, "failures of a conversion before its job fails"),
        K::integer("max_interruptions", &JobsConfig::max_interruptions, 1, 1000,
                   "runs cut short by the daemon's end before the job fails"),
        K::integer("incomplete_grace_seconds", &JobsConfig::incomplete_grace_seconds, 0, kMaxSeconds,
                   "extra wait for a series whose pyramid visibly lacks levels"),
        K::integer("strip_delay_ms", &JobsConfig::strip_delay_ms, 0, 60000, "pause after every strip (a throttle)"),
        K::integer("fault_retry_initial_seconds", &JobsConfig::fault_retry_initial_seconds, 1, kMaxSeconds,
                   "first retry after a storage fault, doubled after each further one"),
        K::integer("fault_retry_max_seconds", &JobsConfig::fault_retry_max_seconds, 1, kMaxSeconds,
                   "longest retry delay after storage faults"),
        K::checks([](const Section& s, JobsConfig& c) {
            check_backoff(s, "fault_retry_", c.fault_retry_initial_seconds, c.fault_retry_max_seconds);
        }),
    };
    return schema;
}

const Schema<ProcessingRule>& rule_schema() {
    using K = Keys<ProcessingRule>;
    static const Schema<ProcessingRule> schema = {
        K::text("coded_stain", &ProcessingRule::match_coded_stain, "match: the slide's stain code; empty: any"),
        K::text("series_description", &ProcessingRule::match_series_description,
                "match: glob (* ?, case-insensitive) on the series description"),
        K::text("study_description", &ProcessingRule::match_study_description,
                "match: glob (* ?, case-insensitive) on the study description"),
        K::text("calling_ae", &ProcessingRule::match_calling_ae, "match: the sender's AE title",
                [](const std::string& v) { return v.empty() ? std::string() : ae_title_problem(v); }),
        K::text("stain", &ProcessingRule::stain, "action: the stain instead of default_stain"),
        K::text("channel", &ProcessingRule::channel, "action: the channel instead of default_channel"),
        K::boolean("skip", &ProcessingRule::skip, "action: leave matching series unconverted"),
        K::number("od_background", &ProcessingRule::od_background, -10.0, 10.0, "action: od_background instead"),
        K::number("od_full", &ProcessingRule::od_full, -10.0, 10.0, "action: od_full instead"),
        K::choice("gate", &ProcessingRule::gate, gate_kind_from_string, gate_kind_name, "action: gate instead"),
        K::integer("gate_size", &ProcessingRule::gate_size, 3, 9, "action: gate_size instead"),
        K::number("gate_floor", &ProcessingRule::gate_floor, 0.0, 10.0, "action: gate_floor instead"),
        K::boolean("estimate_vectors", &ProcessingRule::estimate_vectors, "action: estimate_vectors instead"),
        K::boolean("estimate_floor", &ProcessingRule::estimate_floor, "action: estimate_floor instead"),
    };
    return schema;
}

const Schema<ProcessingConfig>& processing_schema() {
    using K = Keys<ProcessingConfig>;
    static const Schema<ProcessingConfig> schema = {
        K::text(
            "default_stain", [](auto& c) -> auto& { return c.defaults.stain; },
            "stain preset (scalestain stains) or custom vectors \"name:r,g,b;...\""),
        K::text(
            "default_channel", [](auto& c) -> auto& { return c.defaults.channel; }, "the stain's target channel"),
        K::checks([](const Section& s, ProcessingConfig& c) {
            check_stain(s, "default_stain", c.defaults.stain, "default_channel", c.defaults.channel);
        }),
        K::choice(
            "codec", [](auto& c) -> auto& { return c.defaults.codec; }, daemon_codec_from_string,
            [](FrameCodec f) { return to_string(f); }, "derived frames: j2k, rle, jpegls, uncompressed or jpeg"),
        K::integer(
            "jpeg_quality", [](auto& c) -> auto& { return c.defaults.jpeg_quality; }, 1, 100,
            "quality when codec = \"jpeg\""),
        K::boolean("skip_he", &ProcessingConfig::skip_he, "leave H&E slides unconverted"),
        K::boolean(
            "omit_start_level", [](auto& c) -> auto& { return c.defaults.omit_start_level; },
            "leave each pyramid's start level out of its derived series"),
        K::boolean(
            "palette", [](auto& c) -> auto& { return c.defaults.palette; }, "a palette in the maps' optical path"),
        K::custom(
            "carriers", "array of strings", "carriers besides the WSI series: \"parametric-map\"",
            [](const Section& s, ProcessingConfig& c) {
                for (const std::string& carrier : s.strings("carriers")) {
                    if (carrier != "parametric-map")
                        fail(s.origin(), s.key("carriers"), s.node("carriers"),
                             "unknown carrier '" + carrier + "' (known: parametric-map)");
                    c.defaults.parametric_map = true;
                }
            },
            [](const ProcessingConfig& c, toml::table& out) {
                toml::array a;
                if (c.defaults.parametric_map) a.push_back("parametric-map");
                out.insert("carriers", std::move(a));
            }),
        K::number(
            "od_background", [](auto& c) -> auto& { return c.defaults.range.od_background; }, -10.0, 10.0,
            "stain concentration (OD) mapped to 0"),
        K::number(
            "od_full", [](auto& c) -> auto& { return c.defaults.range.od_full; }, -10.0, 10.0,
            "stain concentration (OD) mapped to 255"),
        K::checks([](const Section& s, ProcessingConfig& c) {
            check_range(s, c.defaults.range, c.defaults.stain, c.defaults.channel);
        }),
        K::choice(
            "gate", [](auto& c) -> auto& { return c.defaults.gate.kind; }, gate_kind_from_string, gate_kind_name,
            "spatial gate: median or none"),
        K::integer(
            "gate_size", [](auto& c) -> auto& { return c.defaults.gate.size; }, 3, 9,
            "side of the gate's neighbourhood, pixels"),
        K::number(
            "gate_floor", [](auto& c) -> auto& { return c.defaults.gate.od_floor; }, 0.0, 10.0,
            "median concentration that keeps a pixel"),
        K::checks([](const Section& s, ProcessingConfig& c) { check_gate(s, c.defaults.gate, c.defaults.range); }),
        K::boolean(
            "estimate_vectors", [](auto& c) -> auto& { return c.defaults.estimate_vectors; },
            "estimate the stain vectors from each slide (Macenko), the preset's on fallback"),
        K::boolean(
            "estimate_floor", [](auto& c) -> auto& { return c.defaults.estimate_floor; },
            "the median gate's floor from each slide's noise instead of gate_floor"),
        K::table_array(
            "rules", &ProcessingConfig::rules, rule_schema(), "rules, first match wins",
            std::function<void(const Section&, ProcessingRule&, const ProcessingConfig&)>(
                [](const Section& s, ProcessingRule& r, const ProcessingConfig& p) { check_rule(s, r, p.defaults); })),
    };
    return schema;
}

// A TLS key of a destination: its listener counterpart, refused unless tls = true.
Key<Destination> destination_tls_key(const Key<TlsSettings>& key) {
    Key<Destination> k{key.name, key.type, key.allowed, key.description + " (default: dicom.tls's)"};
    k.read = [key](const Section& s, Destination& d) {
        if (!s.node(key.name)) return;
        if (!d.tls) fail(s.origin(), s.key(key.name), s.node(key.name), "set without tls = true (plain DICOM)");
        key.read(s, *d.tls);
    };
    k.write = [key](const Destination& d, toml::table& out) {
        if (d.tls) key.write(*d.tls, out);
    };
    return k;
}

const Schema<Destination>& destination_schema() {
    using K = Keys<Destination>;
    static const Schema<Destination> schema = [] {
        Schema<Destination> s = {
            K::text("ae_title", &Destination::ae_title, "the peer's AE title (required)", ae_title_problem),
            K::text("host", &Destination::host, "the peer's host name or address (required)"),
            K::integer("port", &Destination::port, 1, 65535, "the peer's port"),
            K::custom(
                "transfer_syntaxes", "array of strings",
                "syntaxes proposed, most wanted first: UIDs or uncompressed, implicit, rle, jpeg, jpegls, j2k",
                [](const Section& s, Destination& d) {
                    if (!s.node("transfer_syntaxes")) return;
                    try {
                        d.transfer_syntaxes = transfer_syntaxes_from_names(s.strings("transfer_syntaxes"));
                    } catch (const Error& e) {
                        fail(s.origin(), s.key("transfer_syntaxes"), s.at("transfer_syntaxes"), e.what());
                    }
                    if (d.transfer_syntaxes.empty())
                        fail(s.origin(), s.key("transfer_syntaxes"), s.at("transfer_syntaxes"),
                             "empty (leave it out for the default: each file's own syntax, then uncompressed)");
                },
                [](const Destination& d, toml::table& out) {
                    toml::array a;
                    for (const auto& uid : d.transfer_syntaxes) a.push_back(uid);
                    out.insert("transfer_syntaxes", std::move(a));
                }),
            // Before the TLS keys: it decides whether they may be given. The prototype holds dicom.tls's.
            K::custom(
                "tls", "boolean", "DICOM TLS to this peer",
                [](const Section& s, Destination& d) {
                    if (!s.boolean("tls", false)) d.tls.reset();
                },
                [](const Destination& d, toml::table& out) { out.insert("tls", d.tls.has_value()); }),
        };
        for (const auto& key : tls_keys()) s.push_back(destination_tls_key(key));
        s.push_back(K::checks([](const Section& sec, Destination& d) {
            for (const auto* missing : {d.ae_title.empty() ? "ae_title" : nullptr, d.host.empty() ? "host" : nullptr})
                if (missing)
                    fail(sec.origin(), sec.key(missing), sec.raw(),
                         "missing (every destination needs ae_title and host)");
            if (d.tls) check_tls(sec, *d.tls, false);
        }));
        return s;
    }();
    return schema;
}

const Schema<OutboxConfig>& outbox_schema() {
    using K = Keys<OutboxConfig>;
    static const Schema<OutboxConfig> schema = {
        K::integer("retry_initial_seconds", &OutboxConfig::retry_initial_seconds, 1, kMaxSeconds,
                   "first retry of a failed send, doubled after each failure"),
        K::integer("retry_max_seconds", &OutboxConfig::retry_max_seconds, 1, kMaxSeconds, "longest retry delay"),
        K::integer("max_attempts", &OutboxConfig::max_attempts, 0, kMaxCount,
                   "transient failures before a send is given up; 0: never"),
        K::checks([](const Section& s, OutboxConfig& c) {
            check_backoff(s, "retry_", c.retry_initial_seconds, c.retry_max_seconds);
        }),
    };
    return schema;
}

const Schema<LogConfig>& log_schema() {
    using K = Keys<LogConfig>;
    static const Schema<LogConfig> schema = {
        K::choice(
            "level", &LogConfig::level, log_level_from_string, [](LogLevel l) { return to_string(l); },
            "debug, info, warn or error"),
        K::choice(
            "format", &LogConfig::format, log_format_from_string, [](LogFormat f) { return to_string(f); },
            "logfmt or json, one event per line on stderr"),
    };
    return schema;
}

const Schema<AuditConfig>& audit_schema() {
    using K = Keys<AuditConfig>;
    static const Schema<AuditConfig> schema = {
        K::text("path", &AuditConfig::path, "file of the audit lines; empty: the normal log"),
    };
    return schema;
}

const Schema<Config>& root_schema() {
    using K = Keys<Config>;
    static const Schema<Config> schema = {
        K::table("dicom", &Config::dicom, dicom_schema(), "the DICOM listener"),
        K::table("http", &Config::http, http_schema(), "the HTTP endpoint"),
        K::table("storage", &Config::storage, storage_schema(), "where instances are kept"),
        K::table("database", &Config::database, database_schema(), "where the index is kept"),
        K::table("node", &Config::node, node_schema(), "this daemon among the nodes"),
        K::table("jobs", &Config::jobs, jobs_schema(), "conversion jobs"),
        K::table("processing", &Config::processing, processing_schema(), "what each series gets"),
        // After dicom: a destination's TLS keys default to dicom.tls's (but require_client_certificate).
        K::named_tables("destinations", &Config::destinations, destination_schema(),
                        "DICOM peers derived series are sent to, by name",
                        std::function<Destination(const Config&)>([](const Config& c) {
                            Destination d;
                            d.tls = c.dicom.tls;
                            d.tls->require_client_certificate = false;
                            return d;
                        })),
        K::table("outbox", &Config::outbox, outbox_schema(), "retries of sends"),
        K::table("log", &Config::log, log_schema(), "the log"),
        K::table("audit", &Config::audit, audit_schema(), "the audit trail"),
    };
    return schema;
}

}  // namespace

Config load_config(const std::string& path, const std::vector<std::string>& overrides) {
    Origin origin(path);
    const toml::table root = read_document(path, overrides, origin);
    Config c;
    read_table(Section(&root, "", origin), root_schema(), c);
    return c;
}

std::string to_toml(const Config& c) {
    std::ostringstream os;
    os << write_table(root_schema(), c, false) << '\n';
    return os.str();
}

std::vector<ConfigKey> config_keys() {
    std::vector<ConfigKey> keys;
    list_keys(root_schema(), "", keys);
    return keys;
}

std::string config_schema_text() { return schema_text(config_keys()); }

}  // namespace scalestain
