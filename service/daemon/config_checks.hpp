// Validation of configuration values that the schema (config.cpp) attaches to its keys: single values (an
// AE title) and checks among the keys of one table (a certificate needs its key). Each failure throws
// Error(InvalidArgument) naming the key to fix and where it came from.
#pragma once

#include <string>
#include <string_view>

#include "pipeline/base/tls_settings.hpp"
#include "service/daemon/config_schema.hpp"
#include "service/jobs/processing_config.hpp"

namespace scalestain::config_checks {

using config_schema::Section;

// Empty when `value` is an AE title (1 to 16 printable characters, no '\'), else why not.
std::string ae_title_problem(const std::string& value);
std::string ipv4_problem(const std::string& value);
std::string address_range_problem(const std::string& value);
std::string public_url_problem(const std::string& value);
// A Check refusing "" with "expected WHAT, got \"\"".
config_schema::Check<std::string> non_empty(std::string what);

// That `stain` names a preset (or custom vectors) with a channel `channel` (the keys that gave them).
void check_stain(const Section& s, std::string_view stain_key, const std::string& stain, std::string_view channel_key,
                 const std::string& channel);
// An importance mapping given in `s`: od_full above od_background, and one the deconvolver accepts.
void check_range(const Section& s, const ImportanceRange& range, const std::string& stain, const std::string& channel);
// A gate given in `s` against its range.
void check_gate(const Section& s, const ImportanceGate& gate, const ImportanceRange& range);
// A certificate needs its private key and a key its certificate; require_client_certificate needs trusted
// certificates, and so does a client (`server` false), which always verifies its peer. The files themselves
// are read when the daemon starts, which names the file that fails.
void check_tls(const Section& s, const TlsSettings& t, bool server);
// A retry backoff PREFIXinitial_seconds .. PREFIXmax_seconds: the max may not be below the initial delay.
void check_backoff(const Section& s, const std::string& prefix, int initial, int max);
// A processing rule against the defaults it leaves to processing: skip or an action, not both nor none;
// the stain, mapping and gate it results in must fit together.
void check_rule(const Section& s, const ProcessingRule& r, const ConversionParams& defaults);

}  // namespace scalestain::config_checks
