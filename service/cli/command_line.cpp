#include "service/cli/command_line.hpp"

#include <charconv>
#include <cmath>

#include "pipeline/base/error.hpp"

namespace scalestain::cli {
namespace {

[[noreturn]] void bad(const std::string& message) { throw Error(ErrorCode::InvalidArgument, message); }

}  // namespace

CommandLine::CommandLine(const std::vector<std::string>& args, const OptionSpec& spec) {
    for (std::size_t i = 0; i < args.size(); ++i) {
        const std::string& a = args[i];
        if (a.size() < 3 || a.rfind("--", 0) != 0) {
            if (a.size() > 1 && a[0] == '-' && a != "-") bad("unknown option '" + a + "' (options are --name)");
            positionals_.push_back(a);
            continue;
        }
        std::string name = a.substr(2);
        std::optional<std::string> inline_value;
        if (const auto eq = name.find('='); eq != std::string::npos) {
            inline_value = name.substr(eq + 1);
            name.resize(eq);
        }
        if (spec.with_value.count(name)) {
            if (inline_value) {
                values_[name] = *inline_value;
            } else {
                if (i + 1 >= args.size()) bad("--" + name + " needs a value");
                values_[name] = args[++i];
            }
        } else if (spec.flags.count(name) || name == "help") {
            if (inline_value) bad("--" + name + " takes no value");
            flags_.insert(name);
        } else {
            bad("unknown option --" + name);
        }
    }
}

std::optional<std::string> CommandLine::value(const std::string& name) const {
    const auto it = values_.find(name);
    if (it == values_.end()) return std::nullopt;
    return it->second;
}

std::string CommandLine::required(const std::string& name) const {
    const auto v = value(name);
    if (!v) bad("missing --" + name);
    return *v;
}

std::string CommandLine::value_or(const std::string& name, const std::string& fallback) const {
    return value(name).value_or(fallback);
}

long long CommandLine::integer_or(const std::string& name, long long fallback, long long min, long long max) const {
    const auto v = value(name);
    if (!v) return fallback;
    long long out = 0;
    const auto [end, ec] = std::from_chars(v->data(), v->data() + v->size(), out);
    if (ec != std::errc() || end != v->data() + v->size())
        bad("--" + name + " expects a whole number, not '" + *v + "'");
    if (out < min || out > max)
        bad("--" + name + " must be between " + std::to_string(min) + " and " + std::to_string(max) + ", not " + *v);
    return out;
}

double CommandLine::real_or(const std::string& name, double fallback, double min, double max) const {
    const auto v = value(name);
    if (!v) return fallback;
    double out = 0;
    const auto [end, ec] = std::from_chars(v->data(), v->data() + v->size(), out);
    if (ec != std::errc() || end != v->data() + v->size() || !std::isfinite(out))
        bad("--" + name + " expects a number, not '" + *v + "'");
    if (out < min || out > max)
        bad("--" + name + " must be between " + std::to_string(min) + " and " + std::to_string(max) + ", not " + *v);
    return out;
}

void CommandLine::expect_positionals(std::size_t n, const std::string& usage) const {
    if (positionals_.size() != n)
        bad("expected " + std::to_string(n) + " argument" + (n == 1 ? "" : "s") + ", got " +
            std::to_string(positionals_.size()) + " (usage: " + usage + ")");
}

}  // namespace scalestain::cli
