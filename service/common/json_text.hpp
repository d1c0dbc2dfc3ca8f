// Value spelling shared by the log lines, the HTTP error bodies, the readiness report and the metrics, so
// every text the daemon emits escapes and prints numbers alike. Thread-safe (pure functions).
#pragma once

#include <string>
#include <string_view>

#include "pipeline/base/json_quote.hpp"  // json_quote: the one JSON string spelling

namespace scalestain {

// The shortest text that reads back as `value`: integral values up to 2^53 without a fraction or exponent
// ("1000000"), others as std::to_chars shortest ("0.25", "1e+300"), non-finite ones as Prometheus spells
// them ("NaN", "+Inf", "-Inf"; these are not JSON numbers).
std::string number_text(double value);

}  // namespace scalestain
