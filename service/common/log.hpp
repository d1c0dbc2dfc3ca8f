// Structured event log of the daemon: one line per event on stderr, as logfmt
//   ts=2024-05-01T12:00:00.123Z level=info event=instance_stored sop=1.2.3 bytes=5120
// or as one JSON object per line. Every function here is thread-safe: a line is formatted by the calling
// thread and written whole under a lock, so lines of concurrent events never interleave.
#pragma once

#include <concepts>
#include <functional>
#include <initializer_list>
#include <string>
#include <string_view>

namespace scalestain {

enum class LogLevel { Debug, Info, Warn, Error };
enum class LogFormat { Logfmt, Json };

// "debug", "info", "warn", "error" / "logfmt", "json".
std::string_view to_string(LogLevel level) noexcept;
std::string_view to_string(LogFormat format) noexcept;
// The level or format named `name` (as to_string). Throw Error(InvalidArgument) listing the names.
LogLevel log_level_from_string(std::string_view name);
LogFormat log_format_from_string(std::string_view name);

// One key=value of an event. Numbers and booleans stay bare in JSON; everything else is a string.
class LogField {
public:
    LogField(std::string_view key, std::string_view value) : key_(key), value_(value) {}
    LogField(std::string_view key, const char* value) : key_(key), value_(value ? value : "") {}
    LogField(std::string_view key, const std::string& value) : key_(key), value_(value) {}
    LogField(std::string_view key, bool value) : key_(key), value_(value ? "true" : "false"), bare_(true) {}
    template <std::integral T>
    requires(!std::same_as<T, bool> && !std::same_as<T, char>) LogField(std::string_view key, T value)
        : key_(key), value_(std::to_string(value)), bare_(true) {}
    LogField(std::string_view key, double value);

    std::string_view key() const noexcept { return key_; }
    const std::string& value() const noexcept { return value_; }
    bool bare() const noexcept { return bare_; }  // a number or boolean

private:
    std::string_view key_;
    std::string value_;
    bool bare_ = false;
};

using LogFields = std::initializer_list<LogField>;

// The text of one line without its newline. `timestamp` is written as given (log_event passes RFC 3339
// UTC with milliseconds). logfmt values are quoted when empty or when they hold a space, '=', '"' or a
// control character; inside quotes '"', '\' and control characters are backslash-escaped.
std::string format_log_line(LogFormat format, std::string_view timestamp, LogLevel level, std::string_view event,
                            LogFields fields);

// The line log_event writes for this event (configured format, stamped now), for streams of their own
// (the audit file).
std::string format_log_event(LogLevel level, std::string_view event, LogFields fields);

// Names this daemon's node in every line log_event and format_log_event write from now on (a last field,
// node=NAME); empty, the default: no such field.
void set_log_node(std::string name);

// Sets the lowest level written and the format. Defaults: Info, Logfmt.
void configure_log(LogLevel min_level, LogFormat format);
// Whether events of `level` are written (to skip building costly fields).
bool log_enabled(LogLevel level) noexcept;
// Replaces the destination of lines (each passed without its newline); nullptr restores stderr. For tests.
void set_log_sink(std::function<void(std::string_view line)> sink);

// Writes one event at `level` when the level is enabled. Never throws: a failing write is dropped.
void log_event(LogLevel level, std::string_view event, LogFields fields = {}) noexcept;
inline void log_debug(std::string_view event, LogFields fields = {}) noexcept {
    log_event(LogLevel::Debug, event, fields);
}
inline void log_info(std::string_view event, LogFields fields = {}) noexcept {
    log_event(LogLevel::Info, event, fields);
}
inline void log_warn(std::string_view event, LogFields fields = {}) noexcept {
    log_event(LogLevel::Warn, event, fields);
}
inline void log_error(std::string_view event, LogFields fields = {}) noexcept {
    log_event(LogLevel::Error, event, fields);
}

}  // namespace scalestain
