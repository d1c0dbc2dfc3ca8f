#include "service/common/log.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <mutex>

#include "pipeline/base/error.hpp"
#include "service/common/json_text.hpp"

namespace scalestain {

namespace {

struct LogState {
    std::atomic<LogLevel> min_level{LogLevel::Info};
    std::atomic<LogFormat> format{LogFormat::Logfmt};
    std::mutex mutex;  // guards sink and serialises writes
    std::function<void(std::string_view)> sink;
    std::string node;  // guarded by mutex
};

LogState& state() {
    static LogState s;
    return s;
}

bool needs_logfmt_quotes(std::string_view value) {
    if (value.empty()) return true;
    for (const char c : value)
        if (c == ' ' || c == '=' || c == '"' || static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return true;
    return false;
}

void append_logfmt_value(std::string& out, std::string_view value) {
    if (!needs_logfmt_quotes(value)) {
        out += value;
        return;
    }
    // logfmt has no escaping rules of its own; JSON's are what logfmt parsers (Loki, lnav) accept.
    out += json_string(value);
}

std::string utc_timestamp() {
    const auto now = std::chrono::system_clock::now();
    const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count();
    const std::time_t seconds = static_cast<std::time_t>(ms / 1000);
    std::tm tm{};
    gmtime_r(&seconds, &tm);
    char buf[80];  // room for any int the compiler cannot rule out
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                  tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms % 1000));
    return buf;
}

}  // namespace

std::string_view to_string(LogLevel level) noexcept {
    switch (level) {
        case LogLevel::Debug:
            return "debug";
        case LogLevel::Info:
            return "info";
        case LogLevel::Warn:
            return "warn";
        case LogLevel::Error:
            return "error";
    }
    return "info";
}

std::string_view to_string(LogFormat format) noexcept { return format == LogFormat::Json ? "json" : "logfmt"; }

LogLevel log_level_from_string(std::string_view name) {
    for (const auto level : {LogLevel::Debug, LogLevel::Info, LogLevel::Warn, LogLevel::Error})
        if (to_string(level) == name) return level;
    throw Error(ErrorCode::InvalidArgument,
                "unknown log level '" + std::string(name) + "' (expected debug, info, warn or error)");
}

LogFormat log_format_from_string(std::string_view name) {
    for (const auto format : {LogFormat::Logfmt, LogFormat::Json})
        if (to_string(format) == name) return format;
    throw Error(ErrorCode::InvalidArgument, "unknown log format '" + std::string(name) + "' (expected logfmt or json)");
}

LogField::LogField(std::string_view key, double value) : key_(key), value_(number_text(value)) {
    // NaN and infinities are no JSON numbers, so they travel as strings.
    bare_ = std::isfinite(value);
}

std::string format_log_line(LogFormat format, std::string_view timestamp, LogLevel level, std::string_view event,
                            LogFields fields) {
    std::string out;
    out.reserve(64 + fields.size() * 24);
    if (format == LogFormat::Json) {
        out += "{\"ts\":" + json_string(timestamp) + ",\"level\":" + json_string(to_string(level)) +
               ",\"event\":" + json_string(event);
        for (const auto& f : fields) {
            out += ',';
            out += json_string(f.key());
            out += ':';
            out += f.bare() ? f.value() : json_string(f.value());
        }
        out += '}';
        return out;
    }
    out += "ts=";
    append_logfmt_value(out, timestamp);
    out += " level=";
    out += to_string(level);
    out += " event=";
    append_logfmt_value(out, event);
    for (const auto& f : fields) {
        out += ' ';
        out += f.key();
        out += '=';
        append_logfmt_value(out, f.value());
    }
    return out;
}

void configure_log(LogLevel min_level, LogFormat format) {
    state().min_level.store(min_level);
    state().format.store(format);
}

bool log_enabled(LogLevel level) noexcept {
    return static_cast<int>(level) >= static_cast<int>(state().min_level.load(std::memory_order_relaxed));
}

void set_log_sink(std::function<void(std::string_view line)> sink) {
    std::lock_guard lock(state().mutex);
    state().sink = std::move(sink);
}

void set_log_node(std::string name) {
    std::lock_guard lock(state().mutex);
    state().node = std::move(name);
}

std::string format_log_event(LogLevel level, std::string_view event, LogFields fields) {
    const LogFormat format = state().format.load();
    std::string line = format_log_line(format, utc_timestamp(), level, event, fields);
    std::string node;
    {
        std::lock_guard lock(state().mutex);
        node = state().node;
    }
    if (node.empty()) return line;
    if (format == LogFormat::Json) {
        line.pop_back();  // the closing brace
        line += ",\"node\":" + json_string(node) + "}";
    } else {
        line += " node=";
        append_logfmt_value(line, node);
    }
    return line;
}

void log_event(LogLevel level, std::string_view event, LogFields fields) noexcept {
    if (!log_enabled(level)) return;
    try {
        auto& s = state();
        std::string line = format_log_event(level, event, fields);
        std::lock_guard lock(s.mutex);
        if (s.sink) {
            s.sink(line);
            return;
        }
        line += '\n';
        std::fwrite(line.data(), 1, line.size(), stderr);
        std::fflush(stderr);
    } catch (...) {
        // A log line is never worth failing the event it describes.
    }
}

}  // namespace scalestain
