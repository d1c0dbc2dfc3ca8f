#include "service/daemon/config_checks.hpp"

#include <arpa/inet.h>

#include <optional>
#include <sstream>

#include "pipeline/deconvolver.hpp"
#include "pipeline/stain_presets.hpp"
#include "service/http/forwarded.hpp"

namespace scalestain::config_checks {

using config_schema::fail;

std::string ae_title_problem(const std::string& value) {
    bool ok = !value.empty() && value.size() <= 16;
    for (const char c : value)
        ok = ok && c != '\\' && static_cast<unsigned char>(c) >= 0x20 && static_cast<unsigned char>(c) < 0x7f;
    return ok ? "" : "'" + value + "' is no AE title (1 to 16 printable characters, no '\\')";
}

std::string ipv4_problem(const std::string& value) {
    in_addr address{};
    return ::inet_pton(AF_INET, value.c_str(), &address) == 1 ? "" : "expected an IPv4 address, got \"" + value + "\"";
}

std::string address_range_problem(const std::string& value) {
    return parse_address_range(value)
               ? ""
               : "expected IP addresses or CIDR ranges (192.0.2.7, 10.0.0.0/8, ::1), got \"" + value + "\"";
}

std::string public_url_problem(const std::string& value) {
    return value.empty() || valid_public_url(value)
               ? ""
               : "expected an http:// or https:// URL of a host[:port] and a path, no query, got \"" + value + "\"";
}

config_schema::Check<std::string> non_empty(std::string what) {
    return [what](const std::string& v) { return v.empty() ? "expected " + what + ", got \"\"" : std::string(); };
}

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

// The message names a key that was given: od_full when it was, else od_background.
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

// The message names gate_floor when it was given, else gate_size, else gate.
void check_gate(const Section& s, const ImportanceGate& gate, const ImportanceRange& range) {
    try {
        gate_levels(gate, range);
    } catch (const Error& e) {
        const std::string key = s.node("gate_floor") ? "gate_floor" : s.node("gate_size") ? "gate_size" : "gate";
        fail(s.origin(), s.key(key), s.node(key), e.what());
    }
}

void check_tls(const Section& s, const TlsSettings& t, bool server) {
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
}

void check_backoff(const Section& s, const std::string& prefix, int initial, int max) {
    const std::string max_key = prefix + "max_seconds";
    if (max < initial)
        fail(s.origin(), s.key(max_key), s.node(max_key),
             "must be at least " + prefix + "initial_seconds (" + std::to_string(initial) + ")");
}

void check_rule(const Section& s, const ProcessingRule& r, const ConversionParams& defaults) {
    const bool has_range = r.od_background || r.od_full;
    const bool has_action = !r.stain.empty() || !r.channel.empty() || has_range || r.sets_gate() || r.sets_estimates();
    if (r.skip && has_action)
        fail(s.origin(), s.key("skip"), s.node("skip"),
             "a rule either skips or sets stain, channel, od_background, od_full or a gate, not both");
    if (!r.skip && !has_action)
        fail(s.origin(), s.prefix(), s.raw(),
             "a rule needs an action: skip = true, stain, channel, od_background, od_full or a gate");
    if (r.skip) return;
    // What the rule leaves out comes from the defaults, so the whole must fit together.
    const ConversionParams params = r.applied_to(defaults);
    check_stain(s, "stain", params.stain, "channel", params.channel);
    if (has_range) check_range(s, params.range, params.stain, params.channel);
    if (has_range || r.sets_gate()) check_gate(s, params.gate, params.range);
}

}  // namespace scalestain::config_checks
