// Processing rules: glob matching, H&E detection (coded and described) and the order in which rules,
// the H&E check and the defaults decide.
#include <gtest/gtest.h>

#include "service/jobs/processing_rules.hpp"

namespace scalestain {
namespace {

const CodedConcept kHematoxylin{"12710003", "SCT", "hematoxylin stain"};
const CodedConcept kEosin{"36879007", "SCT", "water soluble eosin stain"};
const CodedConcept kKi67{"C1234", "99LOCAL", "Ki-67 DAB"};

ProcessingConfig config_with(std::vector<ProcessingRule> rules) {
    ProcessingConfig c;
    c.defaults.stain = "H-DAB";
    c.defaults.channel = "dab";
    c.rules = std::move(rules);
    return c;
}

ProcessingRule convert_rule(std::string stain, std::string channel = {}) {
    ProcessingRule r;
    r.stain = std::move(stain);
    r.channel = std::move(channel);
    return r;
}

TEST(GlobMatch, StarQuestionMarkAndCase) {
    EXPECT_TRUE(glob_match("*Ki-67*", "Biopsy ki-67 stain"));
    EXPECT_TRUE(glob_match("*", ""));
    EXPECT_TRUE(glob_match("a?c", "ABC"));
    EXPECT_TRUE(glob_match("*a*b*c", "xxaxxbxxbc"));  // needs backtracking past the first 'b'
    EXPECT_FALSE(glob_match("a?c", "ac"));
    EXPECT_FALSE(glob_match("Ki-67", "Ki-67 DAB"));  // no implicit wildcard
    EXPECT_FALSE(glob_match("", "x"));
}

TEST(HeSlide, CodedHematoxylinAndEosinOnly) {
    EXPECT_TRUE(is_he_slide({{kHematoxylin, kEosin}, {}, "", "", ""}));
    // By meaning alone, spelled the British way, and in text-only stains.
    EXPECT_TRUE(is_he_slide({{{"X1", "L", "Haematoxylin"}, {"X2", "L", "Eosin Y"}}, {}, "", "", ""}));
    EXPECT_TRUE(is_he_slide({{}, {"hematoxylin", "eosin"}, "", "", ""}));
    EXPECT_TRUE(is_he_slide({{{"X3", "L", "Hematoxylin and eosin stain"}}, {}, "", "", ""}));
    // A third stain, or only one of the two, is not H&E; coded stains win over the description.
    EXPECT_FALSE(is_he_slide({{kHematoxylin, kEosin, kKi67}, {}, "", "", ""}));
    EXPECT_FALSE(is_he_slide({{kHematoxylin}, {}, "H&E", "", ""}));
}

TEST(HeSlide, DescriptionsThatSayHe) {
    for (const char* d : {"H&E", "he", "Lung H-E 40x", "H+E", "h & e", "H and E", "biopsy (HE)", "H/E"})
        EXPECT_TRUE(is_he_slide({{}, {}, d, "", ""})) << d;
    EXPECT_TRUE(is_he_slide({{}, {}, "", "Routine H&E", ""}));
    for (const char* d : {"", "Ki-67", "hematoxylin only", "THE slide", "HER2", "chest", "H-DAB"})
        EXPECT_FALSE(is_he_slide({{}, {}, d, "", ""})) << d;
}

TEST(ProcessingRules, DefaultsWhenNoRuleMatches) {
    const ProcessingDecision d = ProcessingRules(config_with({})).decide({{kKi67}, {}, "Ki-67", "", "SCANNER"});
    EXPECT_FALSE(d.skip);
    EXPECT_EQ(d.stain, "H-DAB");
    EXPECT_EQ(d.channel, "dab");
    EXPECT_EQ(d.rule, "");
    EXPECT_EQ(d.rule_index, -1);
}

TEST(ProcessingRules, HeSkippedUnlessARuleMatchesIt) {
    const SeriesFacts he{{kHematoxylin, kEosin}, {}, "Routine", "", "SCANNER"};
    const ProcessingDecision skipped = ProcessingRules(config_with({})).decide(he);
    EXPECT_TRUE(skipped.skip);
    EXPECT_EQ(skipped.rule, "processing.skip_he");

    ProcessingRule he_rule = convert_rule("H&E", "eosin");
    he_rule.match_coded_stain = "36879007";
    const ProcessingDecision asked = ProcessingRules(config_with({he_rule})).decide(he);
    EXPECT_FALSE(asked.skip);
    EXPECT_EQ(asked.stain, "H&E");
    EXPECT_EQ(asked.channel, "eosin");
    EXPECT_EQ(asked.rule, "processing.rules[0]");

    ProcessingConfig keep_he = config_with({});
    keep_he.skip_he = false;
    EXPECT_FALSE(ProcessingRules(keep_he).decide(he).skip);
}

TEST(ProcessingRules, FirstMatchWinsAndEveryGivenKeyMustMatch) {
    ProcessingRule by_ae;
    by_ae.match_calling_ae = "TESTSCANNER";
    by_ae.skip = true;
    ProcessingRule by_description = convert_rule("H-DAB", "hematoxylin");
    by_description.match_series_description = "*ki-67*";
    by_description.match_study_description = "Breast*";
    ProcessingRule by_stain_meaning = convert_rule("H-DAB");
    by_stain_meaning.match_coded_stain = "ki-67 dab";
    const ProcessingRules rules(config_with({by_ae, by_description, by_stain_meaning}));

    const ProcessingDecision ae = rules.decide({{kKi67}, {}, "KI-67", "Breast biopsy", "TESTSCANNER"});
    EXPECT_TRUE(ae.skip);
    EXPECT_EQ(ae.rule, "processing.rules[0]");
    EXPECT_EQ(ae.rule_index, 0);

    const ProcessingDecision description = rules.decide({{kKi67}, {}, "KI-67", "Breast biopsy", "OTHER"});
    EXPECT_FALSE(description.skip);
    EXPECT_EQ(description.rule, "processing.rules[1]");
    EXPECT_EQ(description.channel, "hematoxylin");

    // The study description does not match rule 1, so the coded stain's meaning (rule 2) decides; the
    // rule names no channel, so the default fills it in.
    const ProcessingDecision stain = rules.decide({{kKi67}, {}, "KI-67", "Lung", "OTHER"});
    EXPECT_EQ(stain.rule, "processing.rules[2]");
    EXPECT_EQ(stain.stain, "H-DAB");
    EXPECT_EQ(stain.channel, "dab");

    // The calling AE compares exactly.
    EXPECT_EQ(rules.decide({{}, {}, "", "", "testscanner"}).rule, "");
}

TEST(ProcessingRules, ARuleCanSetTheImportanceRangeTheRestComesFromTheDefaults) {
    ProcessingRule faint = convert_rule("H-DAB");
    faint.match_series_description = "*faint*";
    faint.od_background = 0.07;
    ProcessingConfig config = config_with({faint});
    config.defaults.range = {0.15, 1.6};
    const ProcessingRules rules(config);
    const ProcessingDecision d = rules.decide({{}, {}, "a faint stain", "", "A"});
    EXPECT_EQ(d.rule, "processing.rules[0]");
    ASSERT_TRUE(d.range.has_value());
    EXPECT_DOUBLE_EQ(d.range->od_background, 0.07);
    EXPECT_DOUBLE_EQ(d.range->od_full, 1.6);  // not set by the rule: processing.od_full
    // Another series takes the defaults, and no range: the workers apply processing.od_*.
    EXPECT_FALSE(rules.decide({{}, {}, "strong", "", "A"}).range.has_value());
}

TEST(ProcessingRules, ARuleCanSetTheGateTheRestComesFromTheDefaults) {
    ProcessingRule faint = convert_rule("H-DAB");
    faint.match_series_description = "*faint*";
    faint.gate_floor = 0.04;
    ProcessingConfig config = config_with({faint});
    config.defaults.gate = {GateKind::Median, 5, 0.06};
    const ProcessingRules rules(config);
    const ProcessingDecision d = rules.decide({{}, {}, "a faint stain", "", "A"});
    ASSERT_TRUE(d.gate.has_value());
    EXPECT_EQ(*d.gate, (ImportanceGate{GateKind::Median, 5, 0.04}));  // size and kind: processing's
    EXPECT_FALSE(d.range.has_value());                                // the rule sets no range
    EXPECT_FALSE(rules.decide({{}, {}, "strong", "", "A"}).gate.has_value());
}

TEST(ProcessingRules, CodedStainMatchesCodeValueAndTextStains) {
    ProcessingRule r = convert_rule("H-DAB");
    r.match_coded_stain = "C1234";
    const ProcessingRules rules(config_with({r}));
    EXPECT_EQ(rules.decide({{kKi67}, {}, "", "", ""}).rule, "processing.rules[0]");
    EXPECT_EQ(rules.decide({{}, {"c1234"}, "", "", ""}).rule, "processing.rules[0]");
    EXPECT_EQ(rules.decide({{kHematoxylin}, {}, "", "", ""}).rule, "");
}

TEST(SeriesFacts, ComeFromTheHeaderAndTheCallingAe) {
    InstanceHeader h;
    h.coded_stains = {kKi67};
    h.text_stains = {"DAB"};
    h.series_description = "S";
    h.study_description = "T";
    const SeriesFacts f = series_facts(h, "AE1");
    EXPECT_EQ(f.coded_stains, h.coded_stains);
    EXPECT_EQ(f.text_stains, h.text_stains);
    EXPECT_EQ(f.series_description, "S");
    EXPECT_EQ(f.study_description, "T");
    EXPECT_EQ(f.calling_ae, "AE1");
}

}  // namespace
}  // namespace scalestain
