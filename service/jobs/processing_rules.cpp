#include "service/jobs/processing_rules.hpp"

#include <algorithm>
#include <cctype>

namespace scalestain {
namespace {

char lower(char c) noexcept { return char(std::tolower(static_cast<unsigned char>(c))); }

std::string lowered(std::string_view s) {
    std::string out(s);
    std::transform(out.begin(), out.end(), out.begin(), lower);
    return out;
}

bool contains(std::string_view text, std::string_view word) { return lowered(text).find(word) != std::string::npos; }

// Code values of CID 8112 "Stain" (SNOMED CT) and the spellings of their meanings.
bool is_hematoxylin(std::string_view value, std::string_view meaning) {
    return value == "12710003" || contains(meaning, "hematoxylin") || contains(meaning, "haematoxylin");
}
bool is_eosin(std::string_view value, std::string_view meaning) {
    return value == "36879007" || contains(meaning, "eosin");
}

// Whether `description` contains H&E as a word: the letters h and e joined by nothing, '&', '-', '+',
// '/' or " and ", with no letter or digit right before or after.
bool says_he(std::string_view description) {
    const std::string d = lowered(description);
    static constexpr std::string_view kJoins[] = {"&", "-", "+", "/", " & ", " and ", ""};
    auto boundary = [&d](std::size_t pos) {
        return pos >= d.size() || !std::isalnum(static_cast<unsigned char>(d[pos]));
    };
    for (std::size_t i = 0; i < d.size(); ++i) {
        if (d[i] != 'h' || (i > 0 && !boundary(i - 1))) continue;
        for (std::string_view join : kJoins) {
            const std::size_t e = i + 1 + join.size();
            if (e < d.size() && d.compare(i + 1, join.size(), join) == 0 && d[e] == 'e' && boundary(e + 1)) return true;
        }
    }
    return false;
}

bool stain_matches(std::string_view pattern, const SeriesFacts& facts) {
    for (const CodedConcept& c : facts.coded_stains)
        if (glob_match(pattern, c.value) || glob_match(pattern, c.meaning)) return true;
    for (const std::string& t : facts.text_stains)
        if (glob_match(pattern, t)) return true;
    return false;
}

bool rule_matches(const ProcessingRule& rule, const SeriesFacts& facts) {
    if (!rule.match_coded_stain.empty() && !stain_matches(rule.match_coded_stain, facts)) return false;
    if (!rule.match_series_description.empty() && !glob_match(rule.match_series_description, facts.series_description))
        return false;
    if (!rule.match_study_description.empty() && !glob_match(rule.match_study_description, facts.study_description))
        return false;
    if (!rule.match_calling_ae.empty() && rule.match_calling_ae != facts.calling_ae) return false;
    return true;
}

}  // namespace

SeriesFacts series_facts(const InstanceHeader& header, const std::string& calling_ae) {
    return {header.coded_stains, header.text_stains, header.series_description, header.study_description, calling_ae};
}

bool is_he_slide(const SeriesFacts& facts) {
    bool hematoxylin = false, eosin = false, other = false;
    // One concept may name both ("hematoxylin and eosin stain").
    auto classify = [&](std::string_view value, std::string_view meaning) {
        const bool h = is_hematoxylin(value, meaning), e = is_eosin(value, meaning);
        hematoxylin |= h;
        eosin |= e;
        other |= !h && !e;
    };
    for (const CodedConcept& c : facts.coded_stains) classify(c.value, c.meaning);
    for (const std::string& t : facts.text_stains) classify({}, t);
    if (!facts.coded_stains.empty() || !facts.text_stains.empty()) return hematoxylin && eosin && !other;
    return says_he(facts.series_description) || says_he(facts.study_description);
}

ProcessingRules::ProcessingRules(ProcessingConfig config) : config_(std::move(config)) {}

ProcessingDecision ProcessingRules::decide(const SeriesFacts& facts) const {
    for (std::size_t i = 0; i < config_.rules.size(); ++i) {
        const ProcessingRule& rule = config_.rules[i];
        if (!rule_matches(rule, facts)) continue;
        ProcessingDecision d;
        d.rule = "processing.rules[" + std::to_string(i) + "]";
        d.rule_index = int(i);
        d.skip = rule.skip;
        if (!rule.skip) {
            const ConversionParams params = rule.applied_to(config_.defaults);
            d.stain = params.stain;
            d.channel = params.channel;
            if (rule.od_background || rule.od_full) d.range = params.range;
            if (rule.sets_gate()) d.gate = params.gate;
            d.estimate_vectors = rule.estimate_vectors;
            d.estimate_floor = rule.estimate_floor;
        }
        return d;
    }
    ProcessingDecision d;
    if (config_.skip_he && is_he_slide(facts)) {
        d.skip = true;
        d.rule = "processing.skip_he";
        return d;
    }
    d.stain = config_.defaults.stain;
    d.channel = config_.defaults.channel;
    return d;
}

}  // namespace scalestain
