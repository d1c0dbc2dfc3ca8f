#include "service/daemon/config.hpp"

#include <arpa/inet.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>
#include <sstream>
#include <toml++/toml.h>

#include "dicom/net/transfer_syntax_plan.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/stain_presets.hpp"
#include "service/http/forwarded.hpp"

namespace scalestain {

namespace {

constexpr long long kMaxCount = 1'000'000;
constexpr long long kMaxSeconds = 365LL * 24 * 3600;

struct Override {
    std::string argument;   // as given: "dicom.port=11112"
    std::string raw_value;  // the text after '='
};

// Where each value came from, for error messages that point at the line or the --set to fix.
class Origin {
public:
    explicit Origin(std::string file) : file_(std::move(file)) {}

    void add_override(const std::string& key, Override o) { overrides_[key] = std::move(o); }

    // The --set that set `key` or one of its parent tables, if any.
    const Override* override_of(const std::string& key) const {
        std::string k = key;
        while (true) {
            if (const auto it = overrides_.find(k); it != overrides_.end()) return &it->second;
            const auto cut = k.find_last_of(".[");
            if (cut == std::string::npos) return nullptr;
            k.erase(cut);
        }
    }

    std::string where(const std::string& key, const toml::node* node) const {
        if (const auto* o = override_of(key)) return "--set " + o->argument;
        if (node && node->source().path && *node->source().path == file_ && node->source().begin.line > 0)
            return file_ + ":" + std::to_string(node->source().begin.line);
        // A key missing from a table that a --set created (destinations.x.host after destinations.x.port=1).
        const auto cut = key.find_last_of(".[");
        if (cut != std::string::npos) {
            const std::string parent = key.substr(0, cut);
            for (const auto& [k, o] : overrides_)
                if (k.starts_with(parent + ".")) return "--set " + o.argument;
        }
        return file_.empty() ? std::string("configuration") : file_;
    }

private:
    std::string file_;
    std::map<std::string, Override> overrides_;
};

[[noreturn]] void fail(const Origin& origin, const std::string& key, const toml::node* node, const std::string& what) {
    throw Error(ErrorCode::InvalidArgument, origin.where(key, node) + ": " + key + ": " + what);
}

std::string describe(const toml::node& node) {
    std::ostringstream os;
    node.visit([&](const auto& v) {
        if constexpr (toml::is_string<decltype(v)>) os << '"' << v.get() << '"';
        else if constexpr (toml::is_table<decltype(v)>) os << "a table";
        else if constexpr (toml::is_array<decltype(v)>) os << "an array";
        else os << v;
    });
    return os.str();
}

// One table of the document with the dotted name of its place, reading known keys and rejecting others.
class Section {
public:
    Section(const toml::table* table, std::string prefix, const Origin& origin)
        : table_(table), prefix_(std::move(prefix)), origin_(origin) {}

    std::string key(std::string_view name) const {
        return prefix_.empty() ? std::string(name) : prefix_ + "." + std::string(name);
    }
    const toml::node* node(std::string_view name) const { return table_ ? table_->get(name) : nullptr; }
    // The node of `name`, or of this table when `name` is absent (for the line of an error about it).
    const toml::node* at(std::string_view name) const {
        const auto* n = node(name);
        return n ? n : table_;
    }
    const Origin& origin() const { return origin_; }
    const std::string& prefix() const { return prefix_; }

    void expect_only(std::initializer_list<std::string_view> known) const {
        if (!table_) return;
        for (const auto& [k, v] : *table_) {
            bool found = false;
            for (const auto name : known) found = found || k.str() == name;
            if (found) continue;
            std::string list;
            for (const auto name : known) list += (list.empty() ? "" : ", ") + std::string(name);
            fail(origin_, key(k.str()), &v, "unknown key (known keys here: " + list + ")");
        }
    }

    std::string string(std::string_view name, std::string fallback) const {
        const auto* n = node(name);
        if (!n) return fallback;
        if (const auto* s = n->as_string()) return s->get();
        // A --set value that read as another TOML type (--set dicom.ae_title=123) was meant as text.
        if (const auto* o = origin_.override_of(key(name)); o && !n->is_table() && !n->is_array()) return o->raw_value;
        fail(origin_, key(name), n, "expected a string, got " + describe(*n));
    }

    long long integer(std::string_view name, long long fallback, long long min, long long max) const {
        const auto* n = node(name);
        if (!n) return fallback;
        const auto* i = n->as_integer();
        if (!i || i->get() < min || i->get() > max)
            fail(origin_, key(name), n,
                 "expected an integer from " + std::to_string(min) + " to " + std::to_string(max) + ", got " +
                     describe(*n));
        return i->get();
    }

    // A finite number (an integer is taken as one: od_full = 1) within [min, max].
    double real(std::string_view name, double fallback, double min, double max) const {
        const auto* n = node(name);
        if (!n) return fallback;
        std::optional<double> v;
        if (const auto* f = n->as_floating_point()) v = f->get();
        if (const auto* i = n->as_integer()) v = double(i->get());
        if (!v || !std::isfinite(*v) || *v < min || *v > max) {
            std::ostringstream range;
            range << "expected a number from " << min << " to " << max << ", got " << describe(*n);
            fail(origin_, key(name), n, range.str());
        }
        return *v;
    }

    bool boolean(std::string_view name, bool fallback) const {
        const auto* n = node(name);
        if (!n) return fallback;
        const auto* b = n->as_boolean();
        if (!b) fail(origin_, key(name), n, "expected true or false, got " + describe(*n));
        return b->get();
    }

    std::vector<std::string> strings(std::string_view name) const {
        const auto* n = node(name);
        if (!n) return {};
        const auto* a = n->as_array();
        if (!a) fail(origin_, key(name), n, "expected an array of strings, got " + describe(*n));
        std::vector<std::string> out;
        for (const auto& item : *a) {
            const auto* s = item.as_string();
            if (!s) fail(origin_, key(name), n, "expected an array of strings, got an element " + describe(item));
            out.push_back(s->get());
        }
        return out;
    }

    Section table(std::string_view name) const {
        const auto* n = node(name);
        if (n && !n->is_table()) fail(origin_, key(name), n, "expected a table, got " + describe(*n));
        return Section(n ? n->as_table() : nullptr, key(name), origin_);
    }

    const toml::table* raw() const { return table_; }

private:
    const toml::table* table_;
    std::string prefix_;
    const Origin& origin_;
};

void check_ae_title(const Section& s, std::string_view name, const std::string& value, bool allow_empty) {
    if (value.empty() && allow_empty) return;
    bool ok = !value.empty() && value.size() <= 16;
    for (const char c : value)
        ok = ok && c != '\\' && static_cast<unsigned char>(c) >= 0x20 && static_cast<unsigned char>(c) < 0x7f;
    if (!ok)
        fail(s.origin(), s.key(name), s.node(name),
             "'" + value + "' is no AE title (1 to 16 printable characters, no '\\')");
}

// Checks that `stain` names a preset (or custom vectors) with a channel `channel`.
void check_stain(const Section& s, std::string_view stain_key, const std::string& stain, std::string_view channel_key,
                 const std::string& channel) {
    std::optional<StainMatrix> matrix;
    try {
        matrix = stain_matrix_from_spec(stain);
    } catch (const Error& e) {
        fail(s.origin(), s.key(stain_key), s.at(stain_key), e.what());
    }
    try {
        static_cast<void>(matrix->channel_index(channel));
    } catch (const Error& e) {
        fail(s.origin(), s.key(channel_key), s.at(channel_key), e.what());
    }
}

// The TLS keys of `s` (pipeline/base/tls_settings.hpp) over `fallback`: of a listener's [*.tls] table (`server`,
// with require_client_certificate), or of a destination with tls = true. A certificate needs its private
// key and a key its certificate; a client always verifies its peer, so it needs trusted certificates. The
// files themselves are read when the daemon starts, which names the file that fails.
TlsSettings read_tls_keys(const Section& s, TlsSettings fallback, bool server) {
    TlsSettings t = std::move(fallback);
    t.certificate = s.string("certificate", t.certificate);
    t.private_key = s.string("private_key", t.private_key);
    t.trusted_certificates = s.string("trusted_certificates", t.trusted_certificates);
    try {
        if (s.node("profile")) t.profile = tls_profile_from_string(s.string("profile", ""));
    } catch (const Error& e) {
        fail(s.origin(), s.key("profile"), s.node("profile"), e.what());
    }
    if (server) t.require_client_certificate = s.boolean("require_client_certificate", t.require_client_certificate);
    if (t.enabled() && t.private_key.empty())
        fail(s.origin(), s.key("private_key"), s.at("private_key"), "missing (a certificate needs its private key)");
    if (!t.enabled() && !t.private_key.empty())
        fail(s.origin(), s.key("certificate"), s.at("certificate"), "missing (a private key needs its certificate)");
    if (t.require_client_certificate && t.trusted_certificates.empty())
        fail(s.origin(), s.key("trusted_certificates"), s.at("trusted_certificates"),
             "missing (require_client_certificate verifies clients against these)");
    if (!server && t.trusted_certificates.empty())
        fail(s.origin(), s.key("trusted_certificates"), s.at("trusted_certificates"),
             "missing (the peer's certificate is verified against these; set it here or in dicom.tls)");
    return t;
}

// A listener's [*.tls] table.
TlsSettings read_tls(const Section& s) {
    s.expect_only({"certificate", "private_key", "trusted_certificates", "profile", "require_client_certificate"});
    return read_tls_keys(s, {}, true);
}

toml::table tls_table(const TlsSettings& t) {
    return toml::table{{"certificate", t.certificate},
                       {"private_key", t.private_key},
                       {"trusted_certificates", t.trusted_certificates},
                       {"profile", std::string(to_string(t.profile))},
                       {"require_client_certificate", t.require_client_certificate}};
}

DicomConfig read_dicom(const Section& s) {
    s.expect_only({"ae_title", "bind", "port", "max_associations", "allowed_calling_aes", "timeout_seconds",
                   "association_timeout_seconds", "tls"});
    DicomConfig c;
    c.ae_title = s.string("ae_title", c.ae_title);
    check_ae_title(s, "ae_title", c.ae_title, false);
    c.bind = s.string("bind", c.bind);
    in_addr address{};
    if (::inet_pton(AF_INET, c.bind.c_str(), &address) != 1)
        fail(s.origin(), s.key("bind"), s.node("bind"), "expected an IPv4 address, got \"" + c.bind + "\"");
    c.port = int(s.integer("port", c.port, 0, 65535));
    c.max_associations = int(s.integer("max_associations", c.max_associations, 1, 1000));
    c.allowed_calling_aes = s.strings("allowed_calling_aes");
    for (const auto& ae : c.allowed_calling_aes) check_ae_title(s, "allowed_calling_aes", ae, false);
    c.timeout_seconds = int(s.integer("timeout_seconds", c.timeout_seconds, 1, 3600));
    c.association_timeout_seconds =
        int(s.integer("association_timeout_seconds", c.association_timeout_seconds, 1, 3600));
    c.tls = read_tls(s.table("tls"));
    return c;
}

HttpConfig read_http(const Section& s) {
    s.expect_only({"bind", "port", "cors_origins", "trusted_proxies", "public_url", "max_stow_bytes",
                   "max_frames_per_request", "max_concurrent_per_client", "viewer_directory", "tokens_file", "tls"});
    HttpConfig c;
    c.bind = s.string("bind", c.bind);
    if (c.bind.empty()) fail(s.origin(), s.key("bind"), s.node("bind"), "expected an IP address, got \"\"");
    c.port = int(s.integer("port", c.port, 0, 65535));
    c.cors_origins = s.strings("cors_origins");
    for (const auto& origin : c.cors_origins)
        if (origin.empty())
            fail(s.origin(), s.key("cors_origins"), s.node("cors_origins"), "expected origins, got \"\"");
    c.trusted_proxies = s.strings("trusted_proxies");
    for (const auto& proxy : c.trusted_proxies)
        if (!parse_address_range(proxy))
            fail(s.origin(), s.key("trusted_proxies"), s.node("trusted_proxies"),
                 "expected IP addresses or CIDR ranges (192.0.2.7, 10.0.0.0/8, ::1), got \"" + proxy + "\"");
    c.public_url = s.string("public_url", c.public_url);
    if (!c.public_url.empty() && !valid_public_url(c.public_url))
        fail(s.origin(), s.key("public_url"), s.node("public_url"),
             "expected an http:// or https:// URL of a host[:port] and a path, no query, got \"" + c.public_url + "\"");
    c.max_stow_bytes = std::uint64_t(s.integer("max_stow_bytes", static_cast<long long>(c.max_stow_bytes), 1,
                                               std::numeric_limits<long long>::max()));
    c.max_frames_per_request = int(s.integer("max_frames_per_request", c.max_frames_per_request, 1, 100000));
    c.max_concurrent_per_client = int(s.integer("max_concurrent_per_client", c.max_concurrent_per_client, 1, 1000));
    c.viewer_directory = s.string("viewer_directory", c.viewer_directory);
    if (c.viewer_directory.empty())
        fail(s.origin(), s.key("viewer_directory"), s.node("viewer_directory"), "expected a folder, got \"\"");
    c.tokens_file = s.string("tokens_file", c.tokens_file);
    c.tls = read_tls(s.table("tls"));
    // A verified client certificate grants nothing by itself: its subject's line gives it a name and a role.
    if (!c.tls.trusted_certificates.empty() && c.tokens_file.empty())
        fail(s.origin(), s.key("tokens_file"), s.at("tokens_file"),
             "missing (client certificates of http.tls.trusted_certificates get their name and role there)");
    return c;
}

AuditConfig read_audit(const Section& s) {
    s.expect_only({"path"});
    AuditConfig c;
    c.path = s.string("path", c.path);
    return c;
}

StorageConfig read_storage(const Section& s) {
    s.expect_only({"path", "min_free_bytes"});
    StorageConfig c;
    c.path = s.string("path", c.path);
    if (c.path.empty()) fail(s.origin(), s.key("path"), s.node("path"), "expected a folder, got \"\"");
    c.min_free_bytes = std::uint64_t(s.integer("min_free_bytes", static_cast<long long>(c.min_free_bytes), 0,
                                               std::numeric_limits<long long>::max()));
    return c;
}

// A retry backoff's bounds, PREFIXinitial_seconds and PREFIXmax_seconds of `s` (each 1 s to a year; `initial`
// and `max` hold the defaults): the max may not be below the initial delay.
void read_backoff(const Section& s, const std::string& prefix, int& initial, int& max) {
    const std::string initial_key = prefix + "initial_seconds";
    const std::string max_key = prefix + "max_seconds";
    initial = int(s.integer(initial_key, initial, 1, kMaxSeconds));
    max = int(s.integer(max_key, max, 1, kMaxSeconds));
    if (max < initial)
        fail(s.origin(), s.key(max_key), s.node(max_key),
             "must be at least " + initial_key + " (" + std::to_string(initial) + ")");
}

JobsConfig read_jobs(const Section& s) {
    s.expect_only({"stable_seconds", "workers", "threads_per_job", "max_attempts", "max_interruptions",
                   "incomplete_grace_seconds", "strip_delay_ms", "fault_retry_initial_seconds",
                   "fault_retry_max_seconds"});
    JobsConfig c;
    c.stable_seconds = int(s.integer("stable_seconds", c.stable_seconds, 0, kMaxSeconds));
    c.workers = int(s.integer("workers", c.workers, 1, 1024));
    c.threads_per_job = int(s.integer("threads_per_job", c.threads_per_job, 0, 1024));
    c.max_attempts = int(s.integer("max_attempts", c.max_attempts, 1, 1000));
    c.max_interruptions = int(s.integer("max_interruptions", c.max_interruptions, 1, 1000));
    c.incomplete_grace_seconds = int(s.integer("incomplete_grace_seconds", c.incomplete_grace_seconds, 0, kMaxSeconds));
    c.strip_delay_ms = int(s.integer("strip_delay_ms", c.strip_delay_ms, 0, 60000));
    read_backoff(s, "fault_retry_", c.fault_retry_initial_seconds, c.fault_retry_max_seconds);
    return c;
}

// Checks an importance mapping (od_background, od_full) given in section `s` for `stain` and `channel`: the
// message names a key that was given there, od_full when it was, else od_background.
void check_range(const Section& s, const ImportanceRange& range, const std::string& stain, const std::string& channel) {
    const bool full_given = s.node("od_full") != nullptr;
    const std::string key = full_given ? "od_full" : "od_background";
    if (!(range.od_full > range.od_background))
        fail(s.origin(), s.key(key), s.node(key),
             full_given ? "must exceed od_background (" + (std::ostringstream() << range.od_background).str() + ")"
                        : "must be below od_full (" + (std::ostringstream() << range.od_full).str() + ")");
    try {  // what else the deconvolver refuses (a range too narrow for its tables) stops start-up too
        Deconvolver(stain_matrix_from_spec(stain), channel, range);
    } catch (const Error& e) {
        fail(s.origin(), s.key(key), s.node(key), e.what());
    }
}

// The gate kind named by key `gate` of section `s`.
GateKind read_gate_kind(const Section& s, GateKind fallback) {
    if (!s.node("gate")) return fallback;
    const std::string name = s.string("gate", "");
    const std::optional<GateKind> kind = parse_gate_kind(name);
    if (!kind) fail(s.origin(), s.key("gate"), s.node("gate"), "must be \"median\" or \"none\", got \"" + name + "\"");
    return *kind;
}

// Checks a gate given in section `s` against its range: the message names gate_floor when it was given.
void check_gate(const Section& s, const ImportanceGate& gate, const ImportanceRange& range) {
    try {
        gate_levels(gate, range);
    } catch (const Error& e) {
        const std::string key = s.node("gate_floor") ? "gate_floor" : s.node("gate_size") ? "gate_size" : "gate";
        fail(s.origin(), s.key(key), s.node(key), e.what());
    }
}

ProcessingRule read_rule(const Section& s, const ProcessingConfig& processing) {
    s.expect_only({"coded_stain", "series_description", "study_description", "calling_ae", "stain", "channel", "skip",
                   "od_background", "od_full", "gate", "gate_size", "gate_floor"});
    ProcessingRule r;
    r.match_coded_stain = s.string("coded_stain", "");
    r.match_series_description = s.string("series_description", "");
    r.match_study_description = s.string("study_description", "");
    r.match_calling_ae = s.string("calling_ae", "");
    check_ae_title(s, "calling_ae", r.match_calling_ae, true);
    r.skip = s.boolean("skip", false);
    r.stain = s.string("stain", "");
    r.channel = s.string("channel", "");
    if (s.node("od_background")) r.od_background = s.real("od_background", 0.0, -10.0, 10.0);
    if (s.node("od_full")) r.od_full = s.real("od_full", 0.0, -10.0, 10.0);
    if (s.node("gate")) r.gate = read_gate_kind(s, GateKind::None);
    if (s.node("gate_size")) r.gate_size = int(s.integer("gate_size", 0, 3, 9));
    if (s.node("gate_floor")) r.gate_floor = s.real("gate_floor", 0.0, 0.0, 10.0);
    const bool has_range = r.od_background || r.od_full;
    const bool has_action = !r.stain.empty() || !r.channel.empty() || has_range || r.sets_gate();
    if (r.skip && has_action)
        fail(s.origin(), s.key("skip"), s.node("skip"),
             "a rule either skips or sets stain, channel, od_background, od_full or a gate, not both");
    if (!r.skip && !has_action)
        fail(s.origin(), s.prefix(), s.raw(),
             "a rule needs an action: skip = true, stain, channel, od_background, od_full or a gate");
    if (!r.skip) {
        // What the rule leaves out comes from the defaults, so the whole must fit together.
        const ConversionParams params = r.applied_to(processing.defaults);
        check_stain(s, "stain", params.stain, "channel", params.channel);
        if (has_range) check_range(s, params.range, params.stain, params.channel);
        if (has_range || r.sets_gate()) check_gate(s, params.gate, params.range);
    }
    return r;
}

ProcessingConfig read_processing(const Section& s) {
    s.expect_only({"default_stain", "default_channel", "codec", "jpeg_quality", "skip_he", "omit_start_level",
                   "palette", "carriers", "od_background", "od_full", "gate", "gate_size", "gate_floor", "rules"});
    ProcessingConfig c;
    ConversionParams& d = c.defaults;
    d.stain = s.string("default_stain", d.stain);
    d.channel = s.string("default_channel", d.channel);
    check_stain(s, "default_stain", d.stain, "default_channel", d.channel);
    if (s.node("codec")) {
        const std::string codec = s.string("codec", "");
        try {
            d.codec = frame_codec_from_string(codec);
        } catch (const Error& e) {
            fail(s.origin(), s.key("codec"), s.node("codec"), e.what());
        }
    }
    d.jpeg_quality = int(s.integer("jpeg_quality", d.jpeg_quality, 1, 100));
    c.skip_he = s.boolean("skip_he", c.skip_he);
    d.omit_start_level = s.boolean("omit_start_level", d.omit_start_level);
    d.palette = s.boolean("palette", d.palette);
    // The carriers of each sensitivity besides its WSI series: "parametric-map".
    for (const std::string& carrier : s.strings("carriers")) {
        if (carrier != "parametric-map")
            fail(s.origin(), s.key("carriers"), s.node("carriers"),
                 "unknown carrier '" + carrier + "' (known: parametric-map)");
        d.parametric_map = true;
    }
    d.range.od_background = s.real("od_background", d.range.od_background, -10.0, 10.0);
    d.range.od_full = s.real("od_full", d.range.od_full, -10.0, 10.0);
    check_range(s, d.range, d.stain, d.channel);
    d.gate.kind = read_gate_kind(s, d.gate.kind);
    d.gate.size = int(s.integer("gate_size", d.gate.size, 3, 9));
    d.gate.od_floor = s.real("gate_floor", d.gate.od_floor, 0.0, 10.0);
    check_gate(s, d.gate, d.range);
    if (const auto* n = s.node("rules")) {
        const auto* rules = n->as_array();
        if (!rules)
            fail(s.origin(), s.key("rules"), n,
                 "expected an array of tables ([[processing.rules]]), got " + describe(*n));
        for (std::size_t i = 0; i < rules->size(); ++i) {
            const auto& item = *rules->get(i);
            const std::string key = s.key("rules") + "[" + std::to_string(i) + "]";
            if (!item.is_table()) fail(s.origin(), key, &item, "expected a table, got " + describe(item));
            c.rules.push_back(read_rule(Section(item.as_table(), key, s.origin()), c));
        }
    }
    return c;
}

// `dicom_tls`: what a destination's TLS keys default to (the listener's, but for the client certificate
// requirement, which is the server's side only).
std::map<std::string, Destination> read_destinations(const Section& s, const TlsSettings& dicom_tls) {
    std::map<std::string, Destination> out;
    if (!s.raw()) return out;
    for (const auto& [name, node] : *s.raw()) {
        const Section d = s.table(name.str());
        d.expect_only({"ae_title", "host", "port", "transfer_syntaxes", "tls", "certificate", "private_key",
                       "trusted_certificates", "profile"});
        Destination dest;
        dest.ae_title = d.string("ae_title", "");
        dest.host = d.string("host", "");
        dest.port = int(d.integer("port", dest.port, 1, 65535));
        if (dest.ae_title.empty())
            fail(s.origin(), d.key("ae_title"), &node, "missing (every destination needs ae_title and host)");
        check_ae_title(d, "ae_title", dest.ae_title, false);
        if (dest.host.empty())
            fail(s.origin(), d.key("host"), &node, "missing (every destination needs ae_title and host)");
        try {
            dest.transfer_syntaxes = transfer_syntaxes_from_names(d.strings("transfer_syntaxes"));
        } catch (const Error& e) {
            fail(s.origin(), d.key("transfer_syntaxes"), d.at("transfer_syntaxes"), e.what());
        }
        if (d.node("transfer_syntaxes") && dest.transfer_syntaxes.empty())
            fail(s.origin(), d.key("transfer_syntaxes"), d.at("transfer_syntaxes"),
                 "empty (leave it out for the default: each file's own syntax, then uncompressed)");
        if (d.boolean("tls", false)) {
            TlsSettings fallback = dicom_tls;
            fallback.require_client_certificate = false;
            dest.tls = read_tls_keys(d, std::move(fallback), false);
        } else {
            for (const std::string_view key : {"certificate", "private_key", "trusted_certificates", "profile"})
                if (d.node(key)) fail(s.origin(), d.key(key), d.node(key), "set without tls = true (plain DICOM)");
        }
        out.emplace(std::string(name.str()), std::move(dest));
    }
    return out;
}

OutboxConfig read_outbox(const Section& s) {
    s.expect_only({"retry_initial_seconds", "retry_max_seconds", "max_attempts"});
    OutboxConfig c;
    c.max_attempts = int(s.integer("max_attempts", c.max_attempts, 0, kMaxCount));
    read_backoff(s, "retry_", c.retry_initial_seconds, c.retry_max_seconds);
    return c;
}

LogConfig read_log(const Section& s) {
    s.expect_only({"level", "format"});
    LogConfig c;
    try {
        if (s.node("level")) c.level = log_level_from_string(s.string("level", ""));
    } catch (const Error& e) {
        fail(s.origin(), s.key("level"), s.node("level"), e.what());
    }
    try {
        if (s.node("format")) c.format = log_format_from_string(s.string("format", ""));
    } catch (const Error& e) {
        fail(s.origin(), s.key("format"), s.node("format"), e.what());
    }
    return c;
}

std::vector<std::string> split_key(const std::string& key) {
    std::vector<std::string> parts;
    std::size_t start = 0;
    while (true) {
        const auto dot = key.find('.', start);
        parts.push_back(key.substr(start, dot - start));
        if (dot == std::string::npos) break;
        start = dot + 1;
    }
    return parts;
}

// The TOML value of an override's text, or the text itself as a string when it is no single TOML value.
toml::table parse_override_value(const std::string& raw) {
    try {
        toml::table parsed = toml::parse("v = " + raw);
        if (parsed.size() == 1 && parsed.contains("v")) return parsed;
    } catch (const toml::parse_error&) {}
    toml::table fallback;
    fallback.insert("v", raw);
    return fallback;
}

void apply_override(toml::table& root, const std::string& argument, Origin& origin) {
    const auto eq = argument.find('=');
    const std::string key = eq == std::string::npos ? std::string() : argument.substr(0, eq);
    const auto parts = split_key(key);
    for (const auto& p : parts)
        if (p.empty())
            throw Error(ErrorCode::InvalidArgument,
                        "--set " + argument + ": expected KEY=VALUE with a dotted key, e.g. dicom.port=11112");
    const std::string raw = argument.substr(eq + 1);
    origin.add_override(key, Override{argument, raw});

    toml::table* table = &root;
    std::string path;
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
        path += (path.empty() ? "" : ".") + parts[i];
        auto* next = table->get(parts[i]);
        if (!next) next = &table->insert(parts[i], toml::table{}).first->second;
        if (!next->is_table())
            throw Error(ErrorCode::InvalidArgument, "--set " + argument + ": " + path + " is not a table");
        table = next->as_table();
    }
    toml::table parsed = parse_override_value(raw);
    parsed.get("v")->visit([&](auto& value) { table->insert_or_assign(parts.back(), std::move(value)); });
}

toml::table parse_file(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
        throw Error(ErrorCode::InvalidArgument, "config file " + path + " does not exist or is no regular file");
    try {
        return toml::parse_file(path);
    } catch (const toml::parse_error& e) {
        throw Error(ErrorCode::InvalidArgument, path + ":" + std::to_string(e.source().begin.line) + ":" +
                                                    std::to_string(e.source().begin.column) +
                                                    ": invalid TOML: " + std::string(e.description()));
    }
}

}  // namespace

Config load_config(const std::string& path, const std::vector<std::string>& overrides) {
    toml::table root = path.empty() ? toml::table{} : parse_file(path);
    Origin origin(path);
    for (const auto& o : overrides) apply_override(root, o, origin);

    const Section top(&root, "", origin);
    top.expect_only({"dicom", "http", "storage", "jobs", "processing", "destinations", "outbox", "log", "audit"});
    Config c;
    c.dicom = read_dicom(top.table("dicom"));
    c.http = read_http(top.table("http"));
    c.storage = read_storage(top.table("storage"));
    c.jobs = read_jobs(top.table("jobs"));
    c.processing = read_processing(top.table("processing"));
    c.destinations = read_destinations(top.table("destinations"), c.dicom.tls);
    c.outbox = read_outbox(top.table("outbox"));
    c.log = read_log(top.table("log"));
    c.audit = read_audit(top.table("audit"));
    return c;
}

std::string to_toml(const Config& c) {
    auto string_array = [](const std::vector<std::string>& values) {
        toml::array a;
        for (const auto& v : values) a.push_back(v);
        return a;
    };
    toml::array rules;
    for (const auto& r : c.processing.rules) {
        toml::table t;
        auto put = [&](std::string_view key, const std::string& value) {
            if (!value.empty()) t.insert(key, value);
        };
        put("coded_stain", r.match_coded_stain);
        put("series_description", r.match_series_description);
        put("study_description", r.match_study_description);
        put("calling_ae", r.match_calling_ae);
        if (r.skip) t.insert("skip", true);
        put("stain", r.stain);
        put("channel", r.channel);
        if (r.od_background) t.insert("od_background", *r.od_background);
        if (r.od_full) t.insert("od_full", *r.od_full);
        if (r.gate) t.insert("gate", std::string(gate_kind_name(*r.gate)));
        if (r.gate_size) t.insert("gate_size", *r.gate_size);
        if (r.gate_floor) t.insert("gate_floor", *r.gate_floor);
        rules.push_back(std::move(t));
    }
    const ConversionParams& p = c.processing.defaults;
    toml::table destinations;
    for (const auto& [name, d] : c.destinations) {
        toml::table t{{"ae_title", d.ae_title}, {"host", d.host}, {"port", d.port}};
        if (!d.transfer_syntaxes.empty()) t.insert("transfer_syntaxes", string_array(d.transfer_syntaxes));
        if (d.tls) {
            toml::table tls = tls_table(*d.tls);
            tls.erase("require_client_certificate");  // a server's setting
            tls.insert("tls", true);
            for (auto&& [key, value] : tls) t.insert(key, value);
        }
        destinations.insert(name, std::move(t));
    }

    const toml::table doc{
        {"dicom", toml::table{{"ae_title", c.dicom.ae_title},
                              {"bind", c.dicom.bind},
                              {"port", c.dicom.port},
                              {"max_associations", c.dicom.max_associations},
                              {"allowed_calling_aes", string_array(c.dicom.allowed_calling_aes)},
                              {"timeout_seconds", c.dicom.timeout_seconds},
                              {"association_timeout_seconds", c.dicom.association_timeout_seconds},
                              {"tls", tls_table(c.dicom.tls)}}},
        {"http", toml::table{{"bind", c.http.bind},
                             {"port", c.http.port},
                             {"cors_origins", string_array(c.http.cors_origins)},
                             {"trusted_proxies", string_array(c.http.trusted_proxies)},
                             {"public_url", c.http.public_url},
                             {"max_stow_bytes", static_cast<std::int64_t>(c.http.max_stow_bytes)},
                             {"max_frames_per_request", c.http.max_frames_per_request},
                             {"max_concurrent_per_client", c.http.max_concurrent_per_client},
                             {"viewer_directory", c.http.viewer_directory},
                             {"tokens_file", c.http.tokens_file},
                             {"tls", tls_table(c.http.tls)}}},
        {"storage", toml::table{{"path", c.storage.path},
                                {"min_free_bytes", static_cast<std::int64_t>(c.storage.min_free_bytes)}}},
        {"jobs", toml::table{{"stable_seconds", c.jobs.stable_seconds},
                             {"workers", c.jobs.workers},
                             {"threads_per_job", c.jobs.threads_per_job},
                             {"max_attempts", c.jobs.max_attempts},
                             {"max_interruptions", c.jobs.max_interruptions},
                             {"incomplete_grace_seconds", c.jobs.incomplete_grace_seconds},
                             {"strip_delay_ms", c.jobs.strip_delay_ms},
                             {"fault_retry_initial_seconds", c.jobs.fault_retry_initial_seconds},
                             {"fault_retry_max_seconds", c.jobs.fault_retry_max_seconds}}},
        {"processing",
         toml::table{{"default_stain", p.stain},
                     {"default_channel", p.channel},
                     {"codec", std::string(to_string(p.codec))},
                     {"jpeg_quality", p.jpeg_quality},
                     {"skip_he", c.processing.skip_he},
                     {"omit_start_level", p.omit_start_level},
                     {"palette", p.palette},
                     {"carriers", string_array(p.parametric_map ? std::vector<std::string>{"parametric-map"}
                                                                : std::vector<std::string>{})},
                     {"od_background", p.range.od_background},
                     {"od_full", p.range.od_full},
                     {"gate", std::string(gate_kind_name(p.gate.kind))},
                     {"gate_size", p.gate.size},
                     {"gate_floor", p.gate.od_floor},
                     {"rules", std::move(rules)}}},
        {"destinations", std::move(destinations)},
        {"outbox", toml::table{{"retry_initial_seconds", c.outbox.retry_initial_seconds},
                               {"retry_max_seconds", c.outbox.retry_max_seconds},
                               {"max_attempts", c.outbox.max_attempts}}},
        {"log",
         toml::table{{"level", std::string(to_string(c.log.level))}, {"format", std::string(to_string(c.log.format))}}},
        {"audit", toml::table{{"path", c.audit.path}}},
    };
    std::ostringstream os;
    os << doc << '\n';
    return os.str();
}

}  // namespace scalestain
