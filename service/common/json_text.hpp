// The daemon's JSON text: every JSON document it writes (error bodies, the job API, the readiness report,
// DICOMweb answers) is built as an nlohmann::ordered_json and spelled by json_text, and the log line's values
// are spelled by it too, so strings are escaped one way everywhere. Also the number spelling the log lines
// and the metrics share. Thread-safe (pure functions).
#pragma once

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace scalestain {

// `value` as compact JSON text. Strings that are not UTF-8 are not refused: DICOM strings are in the
// data set's Specific Character Set (often ISO 8859-1), and a job error or a log value may quote such bytes;
// an answer that throws would lose the whole response for one byte. Each invalid byte becomes U+FFFD
// (error_handler_t::replace), so the text is always valid UTF-8 and valid JSON.
std::string json_text(const nlohmann::ordered_json& value);

// The JSON string literal (with its quotes) of `text`, as json_text spells it: for the log line, which
// is written field by field.
std::string json_string(std::string_view text);

// The shortest text that reads back as `value`: integral values up to 2^53 without a fraction or exponent
// ("1000000"), others as std::to_chars shortest ("0.25", "1e+300"), non-finite ones as Prometheus spells
// them ("NaN", "+Inf", "-Inf"; these are not JSON numbers).
std::string number_text(double value);

}  // namespace scalestain
