// Value spelling shared by the log lines, the HTTP error bodies, the readiness report and the metrics, so
// every text the daemon emits escapes and prints numbers alike. Thread-safe (pure functions).
#pragma once

#include <string>
#include <string_view>

namespace scalestain {

// `text` as a JSON string literal with its quotes: '"' and '\' escaped, control characters as \n, \t, \r
// or \u00XX. Bytes >= 0x80 pass through unchanged (UTF-8 stays UTF-8).
std::string json_quote(std::string_view text);

// The shortest text that reads back as `value`: integral values up to 2^53 without a fraction or exponent
// ("1000000"), others as std::to_chars shortest ("0.25", "1e+300"), non-finite ones as Prometheus spells
// them ("NaN", "+Inf", "-Inf"; these are not JSON numbers).
std::string number_text(double value);

}  // namespace scalestain
