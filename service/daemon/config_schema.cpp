#include "service/daemon/config_schema.hpp"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

namespace scalestain::config_schema {

const Override* Origin::override_of(const std::string& key) const {
    std::string k = key;
    while (true) {
        if (const auto it = overrides_.find(k); it != overrides_.end()) return &it->second;
        const auto cut = k.find_last_of(".[");
        if (cut == std::string::npos) return nullptr;
        k.erase(cut);
    }
}

std::string Origin::where(const std::string& key, const toml::node* node) const {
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

void fail(const Origin& origin, const std::string& key, const toml::node* node, const std::string& what) {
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

std::string toml_text(const toml::node& node) {
    if (const auto* f = node.as_floating_point()) {  // the shortest text that reads back the same: 0.17
        char text[32];
        const auto end = std::to_chars(text, text + sizeof text, f->get()).ptr;
        std::string out(text, end);
        if (out.find_first_of(".e") == std::string::npos) out += ".0";
        return out;
    }
    toml::table one;
    one.insert("v", node);
    std::ostringstream os;
    os << one;
    const std::string text = os.str();
    return text.substr(text.find('=') + 2);
}

std::string Section::key(std::string_view name) const {
    return prefix_.empty() ? std::string(name) : prefix_ + "." + std::string(name);
}

void Section::expect_only(const std::vector<std::string_view>& known) const {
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

std::string Section::string(std::string_view name) const {
    const auto* n = node(name);
    if (!n) return {};
    if (const auto* s = n->as_string()) return s->get();
    // A --set value that read as another TOML type (--set dicom.ae_title=123) was meant as text.
    if (const auto* o = origin_.override_of(key(name)); o && !n->is_table() && !n->is_array()) return o->raw_value;
    fail(origin_, key(name), n, "expected a string, got " + describe(*n));
}

long long Section::integer(std::string_view name, long long min, long long max) const {
    const auto* n = node(name);
    const auto* i = n ? n->as_integer() : nullptr;
    if (!i || i->get() < min || i->get() > max)
        fail(origin_, key(name), n,
             "expected an integer from " + std::to_string(min) + " to " + std::to_string(max) + ", got " +
                 (n ? describe(*n) : std::string("nothing")));
    return i->get();
}

double Section::real(std::string_view name, double min, double max) const {
    const auto* n = node(name);
    std::optional<double> v;
    if (const auto* f = n ? n->as_floating_point() : nullptr) v = f->get();
    if (const auto* i = n ? n->as_integer() : nullptr) v = double(i->get());
    if (!v || !std::isfinite(*v) || *v < min || *v > max) {
        std::ostringstream range;
        range << "expected a number from " << min << " to " << max << ", got "
              << (n ? describe(*n) : std::string("nothing"));
        fail(origin_, key(name), n, range.str());
    }
    return *v;
}

bool Section::boolean(std::string_view name, bool fallback) const {
    const auto* n = node(name);
    if (!n) return fallback;
    const auto* b = n->as_boolean();
    if (!b) fail(origin_, key(name), n, "expected true or false, got " + describe(*n));
    return b->get();
}

std::vector<std::string> Section::strings(std::string_view name) const {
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

Section Section::table(std::string_view name) const {
    const auto* n = node(name);
    if (n && !n->is_table()) fail(origin_, key(name), n, "expected a table, got " + describe(*n));
    return Section(n ? n->as_table() : nullptr, key(name), origin_);
}

namespace {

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

toml::table read_document(const std::string& path, const std::vector<std::string>& overrides, Origin& origin) {
    toml::table root = path.empty() ? toml::table{} : parse_file(path);
    for (const auto& o : overrides) apply_override(root, o, origin);
    return root;
}

std::string schema_text(const std::vector<ConfigKey>& keys) {
    std::string out = "# KEY\tTYPE\tDEFAULT\tALLOWED\tDESCRIPTION\n";
    for (const auto& k : keys)
        out += k.path + "\t" + k.type + "\t" + k.default_toml + (k.build_default ? " (this build's)" : "") + "\t" +
               k.allowed + "\t" + k.description + "\n";
    return out;
}

namespace detail {

std::string range_text(long long min, long long max) {
    if (max == std::numeric_limits<long long>::max()) return ">= " + std::to_string(min);
    return std::to_string(min) + ".." + std::to_string(max);
}

std::string range_text(double min, double max) {
    std::ostringstream os;
    os << min << ".." << max;
    return os.str();
}

}  // namespace detail

}  // namespace scalestain::config_schema
