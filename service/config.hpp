// The daemon's configuration: a TOML file (deploy/scalestaind.toml documents every key) plus `--set
// KEY=VALUE` overrides. Every key has a default, so no file at all is a valid configuration. Components
// take the plain values they need in their constructors, never this struct, so they stay testable alone.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "dicom/frame_encoder.hpp"
#include "pipeline/deconvolver.hpp"
#include "service/slide_converter.hpp"
#include "service/log.hpp"

namespace scalestain {

struct DicomConfig {
    std::string ae_title = "SCALESTAIN";
    int port = 11112;  // 0: an ephemeral port (tests)
    int max_associations = 8;
    std::vector<std::string> allowed_calling_aes;  // empty: any calling AE title is accepted
    int timeout_seconds = 30;                      // ACSE and DIMSE timeouts

    bool operator==(const DicomConfig&) const = default;
};

struct HttpConfig {
    std::string bind = "127.0.0.1";
    int port = 8080;  // 0: an ephemeral port, logged as event=http_listening

    bool operator==(const HttpConfig&) const = default;
};

struct StorageConfig {
    std::string path = "/var/lib/scalestain";
    std::uint64_t min_free_bytes = std::uint64_t(1) << 30;  // stores are refused below this

    bool operator==(const StorageConfig&) const = default;
};

struct JobsConfig {
    int stable_seconds = 30;  // a series is converted once no instance arrived for this long
    int workers = 1;          // series converted at once
    int threads_per_job = 0;  // 0: one per core
    int max_attempts = 3;

    bool operator==(const JobsConfig&) const = default;
};

// A processing rule: every given `match_*` must match (globs compare case-insensitively); the first
// matching rule decides. The action is either skip, or a stain, channel and/or importance mapping replacing
// the defaults.
struct ProcessingRule {
    std::string match_coded_stain;        // empty: any
    std::string match_series_description; // glob; empty: any
    std::string match_study_description;  // glob; empty: any
    std::string match_calling_ae;         // empty: any
    bool skip = false;
    std::string stain;    // empty: processing.default_stain
    std::string channel;  // empty: processing.default_channel
    // The importance mapping for this rule's slides (a stain fainter or stronger than H-DAB's DAB); unset:
    // processing.od_background / od_full.
    std::optional<double> od_background;
    std::optional<double> od_full;

    bool operator==(const ProcessingRule&) const = default;
};

struct ProcessingConfig {
    std::string default_stain = "H-DAB";  // preset name or custom vectors (stain_matrix_from_spec)
    std::string default_channel = "dab";
    FrameCodec codec = ConversionOptions{}.codec;  // the fastest lossless codec: see dicom/frame_encoder.hpp
    int jpeg_quality = 90;  // for codec "jpeg" only
    bool skip_he = true;    // H&E slides carry no target stain: do not convert them
    bool omit_start_level = ConversionOptions{}.omit_start_level;  // derived series without their start level
    ImportanceRange range{};       // od_background, od_full: the mapping of concentrations to 8 bits
    std::vector<ProcessingRule> rules;

    bool operator==(const ProcessingConfig&) const = default;
};

struct Destination {
    std::string ae_title;
    std::string host;
    int port = 104;

    bool operator==(const Destination&) const = default;
};

struct OutboxConfig {
    int retry_initial_seconds = 30;  // first retry delay, doubled after each failure
    int retry_max_seconds = 3600;

    bool operator==(const OutboxConfig&) const = default;
};

struct LogConfig {
    LogLevel level = LogLevel::Info;
    LogFormat format = LogFormat::Logfmt;

    bool operator==(const LogConfig&) const = default;
};

struct Config {
    DicomConfig dicom;
    HttpConfig http;
    StorageConfig storage;
    JobsConfig jobs;
    ProcessingConfig processing;
    std::map<std::string, Destination> destinations;  // by name (the TOML table name)
    OutboxConfig outbox;
    LogConfig log;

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

}  // namespace scalestain
