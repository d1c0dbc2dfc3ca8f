// The machinery of the configuration schema; service/daemon/config.cpp declares the keys with it. Each TOML
// table has a Schema: its keys in order, each declared once with its name, type, validation, a one-line
// description and the struct field it binds. From that one list the table is read (unknown keys refused
// listing the known ones, wrong types refused naming the key and where it came from), printed
// (--print-config) and listed (--print-schema, which tests hold deploy/scalestaind.toml against). A key's
// default is its field's member initialiser: reading starts from a default-constructed struct and only
// overwrites what the table gives.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>
#include <toml++/toml.h>

#include "pipeline/base/error.hpp"
#include "service/daemon/config.hpp"

namespace scalestain::config_schema {

struct Override {
    std::string argument;   // as given: "dicom.port=11112"
    std::string raw_value;  // the text after '='
};

// Where each value came from, for error messages that point at the line or the --set to fix.
class Origin {
public:
    explicit Origin(std::string file) : file_(std::move(file)) {}
    void add_override(const std::string& key, Override o) { overrides_[key] = std::move(o); }
    // The --set that set `key` or one of its parent tables, if any.
    const Override* override_of(const std::string& key) const;
    std::string where(const std::string& key, const toml::node* node) const;

private:
    std::string file_;
    std::map<std::string, Override> overrides_;
};

[[noreturn]] void fail(const Origin& origin, const std::string& key, const toml::node* node, const std::string& what);

// A value as an error message shows it: "x" quoted, a table or array by kind.
std::string describe(const toml::node& node);

// One table of the document with the dotted name of its place: typed reads of its keys, each refusing a
// value of another type with a message naming the key.
class Section {
public:
    Section(const toml::table* table, std::string prefix, const Origin& origin)
        : table_(table), prefix_(std::move(prefix)), origin_(origin) {}

    std::string key(std::string_view name) const;
    const toml::node* node(std::string_view name) const { return table_ ? table_->get(name) : nullptr; }
    // The node of `name`, or of this table when `name` is absent (for the line of an error about it).
    const toml::node* at(std::string_view name) const {
        const auto* n = node(name);
        return n ? n : table_;
    }
    const Origin& origin() const { return origin_; }
    const std::string& prefix() const { return prefix_; }
    const toml::table* raw() const { return table_; }

    void expect_only(const std::vector<std::string_view>& known) const;
    std::string string(std::string_view name) const;
    long long integer(std::string_view name, long long min, long long max) const;
    double real(std::string_view name, double min, double max) const;  // an integer is a number too
    bool boolean(std::string_view name, bool fallback) const;
    std::vector<std::string> strings(std::string_view name) const;
    Section table(std::string_view name) const;  // an empty Section when absent

private:
    const toml::table* table_;
    std::string prefix_;
    const Origin& origin_;
};

// A check of one value: the error message, or empty when the value is valid.
template <class V>
using Check = std::function<std::string(const V&)>;

template <class T>
struct Key {
    std::string name;     // empty: a check among the keys above (Keys::checks), no key of its own
    std::string type;     // as --print-schema lists it: "integer", "string", "table", ...
    std::string allowed;  // "0..65535" (the description says what an enumeration allows)
    std::string description;
    std::function<void(const Section&, T&)> read;       // reads the key where the table gives it, validated
    std::function<void(const T&, toml::table&)> write;  // puts the value (nothing for an empty optional)
    std::function<void(const std::string& path, std::vector<ConfigKey>&)> nested;  // a table's own keys
    bool build_default = false;  // the default depends on the build (a path of the source tree)
};

template <class T>
using Schema = std::vector<Key<T>>;

// Reads the keys of `schema` that `s` gives into `value` (which holds the defaults), refusing other keys.
template <class T>
void read_table(const Section& s, const Schema<T>& schema, T& value) {
    std::vector<std::string_view> names;
    for (const auto& k : schema)
        if (!k.name.empty()) names.push_back(k.name);
    s.expect_only(names);
    for (const auto& k : schema) k.read(s, value);
}

// `value` as a TOML table; `sparse` (the entries of named tables and arrays) leaves out what equals the
// default.
template <class T>
toml::table write_table(const Schema<T>& schema, const T& value, bool sparse) {
    static const T defaults{};
    toml::table out;
    for (const auto& k : schema) {
        if (!k.write) continue;
        toml::table mine;
        k.write(value, mine);
        if (sparse) {
            toml::table theirs;
            k.write(defaults, theirs);
            if (mine == theirs) continue;
        }
        for (auto&& [name, node] : mine) out.insert(name, node);
    }
    return out;
}

// The value as TOML writes it: "text", 42, ["a"].
std::string toml_text(const toml::node& node);

// The document of file `path` (empty: none) with `overrides` ("dotted.key=VALUE") applied, recorded in
// `origin`. VALUE is read as a TOML value or, when it is no valid one, as a plain string.
toml::table read_document(const std::string& path, const std::vector<std::string>& overrides, Origin& origin);

// --print-schema: one line per key, tab-separated: KEY TYPE DEFAULT ALLOWED DESCRIPTION.
std::string schema_text(const std::vector<ConfigKey>& keys);

template <class T>
void list_keys(const Schema<T>& schema, const std::string& prefix, std::vector<ConfigKey>& out) {
    static const T defaults{};
    toml::table written;
    for (const auto& k : schema)
        if (k.write) k.write(defaults, written);
    for (const auto& k : schema) {
        if (k.name.empty()) continue;
        ConfigKey c{
            prefix.empty() ? k.name : prefix + "." + k.name, k.type, "", k.allowed, k.description, k.build_default};
        if (const auto* n = written.get(k.name); n && !n->is_table() && !k.nested) c.default_toml = toml_text(*n);
        const std::string path = c.path;  // out grows below
        out.push_back(std::move(c));
        if (k.nested) k.nested(path, out);
    }
}

namespace detail {
template <class F>
struct Plain {
    using type = F;
};
template <class V>
struct Plain<std::optional<V>> {
    using type = V;
};
// The field's value, or nullptr for an empty optional.
template <class F>
const auto* value_of(const F& field) {
    if constexpr (std::is_same_v<F, typename Plain<F>::type>) return &field;
    else return field ? &*field : nullptr;
}
template <class T, class Ref>
using Field = std::remove_cvref_t<std::invoke_result_t<Ref, T&>>;
template <class T, class Ref>
using Value = typename Plain<Field<T, Ref>>::type;

std::string range_text(long long min, long long max);
std::string range_text(double min, double max);
}  // namespace detail

// The kinds of keys of a table of type T. `ref` binds the field: a member pointer (&DicomConfig::port) or
// an accessor ([](auto& c) -> auto& { return c.defaults.stain; }); a std::optional field stays empty unless
// the key is given.
template <class T>
struct Keys {
    template <class Ref>
    static Key<T> text(std::string name, Ref ref, std::string description, Check<std::string> check = {}) {
        Key<T> k{name, "string", "", std::move(description)};
        k.read = [name, ref, check](const Section& s, T& t) {
            if (!s.node(name)) return;
            std::string v = s.string(name);
            if (check)
                if (const std::string e = check(v); !e.empty()) fail(s.origin(), s.key(name), s.node(name), e);
            std::invoke(ref, t) = std::move(v);
        };
        k.write = [name, ref](const T& t, toml::table& out) {
            if (const auto* v = detail::value_of(std::invoke(ref, t))) out.insert(name, *v);
        };
        return k;
    }

    template <class Ref>
    static Key<T> integer(std::string name, Ref ref, long long min, long long max, std::string description) {
        using V = detail::Value<T, Ref>;
        Key<T> k{name, "integer", detail::range_text(min, max), std::move(description)};
        k.read = [name, ref, min, max](const Section& s, T& t) {
            if (s.node(name)) std::invoke(ref, t) = V(s.integer(name, min, max));
        };
        k.write = [name, ref](const T& t, toml::table& out) {
            if (const auto* v = detail::value_of(std::invoke(ref, t))) out.insert(name, static_cast<std::int64_t>(*v));
        };
        return k;
    }

    template <class Ref>
    static Key<T> number(std::string name, Ref ref, double min, double max, std::string description) {
        Key<T> k{name, "number", detail::range_text(min, max), std::move(description)};
        k.read = [name, ref, min, max](const Section& s, T& t) {
            if (s.node(name)) std::invoke(ref, t) = s.real(name, min, max);
        };
        k.write = [name, ref](const T& t, toml::table& out) {
            if (const auto* v = detail::value_of(std::invoke(ref, t))) out.insert(name, double(*v));
        };
        return k;
    }

    template <class Ref>
    static Key<T> boolean(std::string name, Ref ref, std::string description) {
        Key<T> k{name, "boolean", "", std::move(description)};
        k.read = [name, ref](const Section& s, T& t) {
            if (s.node(name)) std::invoke(ref, t) = s.boolean(name, false);
        };
        k.write = [name, ref](const T& t, toml::table& out) {
            if (const auto* v = detail::value_of(std::invoke(ref, t))) out.insert(name, bool(*v));
        };
        return k;
    }

    // A string naming one of a set of values: `parse` throws Error naming the accepted ones, `print` is its
    // inverse.
    template <class Ref, class Parse, class Print>
    static Key<T> choice(std::string name, Ref ref, Parse parse, Print print, std::string description) {
        Key<T> k{name, "string", "", std::move(description)};
        k.read = [name, ref, parse](const Section& s, T& t) {
            if (!s.node(name)) return;
            const std::string text = s.string(name);  // outside the try: its error names the key already
            try {
                std::invoke(ref, t) = parse(text);
            } catch (const Error& e) {
                fail(s.origin(), s.key(name), s.node(name), e.what());
            }
        };
        k.write = [name, ref, print](const T& t, toml::table& out) {
            if (const auto* v = detail::value_of(std::invoke(ref, t))) out.insert(name, std::string(print(*v)));
        };
        return k;
    }

    // An array of strings, each checked by `check`.
    template <class Ref>
    static Key<T> strings(std::string name, Ref ref, std::string description, Check<std::string> check = {}) {
        Key<T> k{name, "array of strings", "", std::move(description)};
        k.read = [name, ref, check](const Section& s, T& t) {
            if (!s.node(name)) return;
            std::vector<std::string> v = s.strings(name);
            if (check)
                for (const auto& item : v)
                    if (const std::string e = check(item); !e.empty()) fail(s.origin(), s.key(name), s.node(name), e);
            std::invoke(ref, t) = std::move(v);
        };
        k.write = [name, ref](const T& t, toml::table& out) {
            toml::array a;
            for (const auto& item : std::invoke(ref, t)) a.push_back(item);
            out.insert(name, std::move(a));
        };
        return k;
    }

    // A key whose value is no plain field: `read(section, value)` runs whether or not the key is given.
    static Key<T> custom(std::string name, std::string type, std::string description,
                         std::function<void(const Section&, T&)> read,
                         std::function<void(const T&, toml::table&)> write) {
        return Key<T>{std::move(name), std::move(type), "", std::move(description), std::move(read), std::move(write)};
    }

    // A sub-table ([dicom.tls]) with its own schema.
    template <class Ref, class S>
    static Key<T> table(std::string name, Ref ref, const Schema<S>& schema, std::string description) {
        Key<T> k{name, "table", "", std::move(description)};
        k.read = [name, ref, &schema](const Section& s, T& t) {
            read_table(s.table(name), schema, std::invoke(ref, t));
        };
        k.write = [name, ref, &schema](const T& t, toml::table& out) {
            out.insert(name, write_table(schema, std::invoke(ref, t), false));
        };
        k.nested = [&schema](const std::string& path, std::vector<ConfigKey>& out) { list_keys(schema, path, out); };
        return k;
    }

    // Tables by name ([destinations.NAME]), each read by `schema` over `prototype(parent)`, which may take
    // defaults from keys read before.
    template <class Ref, class E>
    static Key<T> named_tables(std::string name, Ref ref, const Schema<E>& schema, std::string description,
                               std::function<E(const T&)> prototype) {
        Key<T> k{name, "tables by name", "", std::move(description)};
        k.read = [name, ref, &schema, prototype](const Section& s, T& t) {
            const Section all = s.table(name);
            if (!all.raw()) return;
            auto& map = std::invoke(ref, t);
            for (const auto& [entry, node] : *all.raw()) {
                E value = prototype(t);
                read_table(all.table(entry.str()), schema, value);
                map.emplace(std::string(entry.str()), std::move(value));
            }
        };
        k.write = [name, ref, &schema](const T& t, toml::table& out) {
            toml::table all;
            for (const auto& [entry, value] : std::invoke(ref, t)) all.insert(entry, write_table(schema, value, true));
            out.insert(name, std::move(all));
        };
        k.nested = [&schema](const std::string& path, std::vector<ConfigKey>& out) {
            list_keys(schema, path + ".NAME", out);
        };
        return k;
    }

    // An array of tables ([[processing.rules]]), each read by `schema`, then checked by `finish(section,
    // entry, parent)` against keys read before.
    template <class Ref, class E>
    static Key<T> table_array(std::string name, Ref ref, const Schema<E>& schema, std::string description,
                              std::function<void(const Section&, E&, const T&)> finish) {
        Key<T> k{name, "array of tables", "", std::move(description)};
        k.read = [name, ref, &schema, finish](const Section& s, T& t) {
            const auto* n = s.node(name);
            if (!n) return;
            const auto* items = n->as_array();
            if (!items)
                fail(s.origin(), s.key(name), n,
                     "expected an array of tables ([[" + s.key(name) + "]]), got " + describe(*n));
            for (std::size_t i = 0; i < items->size(); ++i) {
                const auto& item = *items->get(i);
                const std::string key = s.key(name) + "[" + std::to_string(i) + "]";
                if (!item.is_table()) fail(s.origin(), key, &item, "expected a table, got " + describe(item));
                const Section entry(item.as_table(), key, s.origin());
                E value{};
                read_table(entry, schema, value);
                finish(entry, value, t);
                std::invoke(ref, t).push_back(std::move(value));
            }
        };
        k.write = [name, ref, &schema](const T& t, toml::table& out) {
            toml::array all;
            for (const auto& value : std::invoke(ref, t)) all.push_back(write_table(schema, value, true));
            out.insert(name, std::move(all));
        };
        k.nested = [&schema](const std::string& path, std::vector<ConfigKey>& out) {
            list_keys(schema, path + "[]", out);
        };
        return k;
    }

    // Checks among the keys above it (a certificate needs its key), run at its place in the schema.
    static Key<T> checks(std::function<void(const Section&, T&)> check) {
        Key<T> k;
        k.read = std::move(check);
        return k;
    }
};

}  // namespace scalestain::config_schema
