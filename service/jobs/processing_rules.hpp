// Which processing a received series gets: the configured rules (processing.rules, first match wins),
// then the H&E check (processing.skip_he), then the defaults (processing.default_stain/default_channel).
// A rule that matches decides, also for an H&E slide: that is how a rule "asks for" H&E slides.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "dicom/core/instance_header.hpp"
#include "service/common/glob_match.hpp"
#include "service/jobs/processing_config.hpp"

namespace scalestain {

// What the rules look at, read from one instance of the series (all instances of a slide share them).
struct SeriesFacts {
    std::vector<CodedConcept> coded_stains;  // Specimen Preparation Sequence, coded
    std::vector<std::string> text_stains;    // Specimen Preparation Sequence, text only
    std::string series_description;
    std::string study_description;
    std::string calling_ae;  // of the association that sent the series
};

// The facts of a series from the header of one of its instances and the AE title that sent it.
SeriesFacts series_facts(const InstanceHeader& header, const std::string& calling_ae);

struct ProcessingDecision {
    bool skip = false;
    std::string stain;    // set when !skip
    std::string channel;  // set when !skip
    // Set when the deciding rule sets od_background or od_full (the other from processing.*); unset: the
    // workers' processing.od_background / od_full.
    std::optional<ImportanceRange> range;
    // Set when the deciding rule sets gate, gate_size or gate_floor (the others from processing.*); unset:
    // the workers' processing.gate*.
    std::optional<ImportanceGate> gate;
    // Set when the deciding rule sets estimate_vectors / estimate_floor; unset: the workers' processing.*.
    std::optional<bool> estimate_vectors;
    std::optional<bool> estimate_floor;
    // Who decided, for logs and the job record: "processing.rules[N]" (N from 0, as in the TOML array),
    // "processing.skip_he", or "" for the defaults.
    std::string rule;
    int rule_index = -1;  // N for a rule, else -1
};

// True for a hematoxylin and eosin slide: its stains (coded or text) are hematoxylin and eosin and
// nothing else, or, when it names no stain at all, a series or study description that says H&E (also
// written HE, H-E, H+E or "H and E" as a word of its own). Pure, thread-safe.
bool is_he_slide(const SeriesFacts& facts);

class ProcessingRules {
public:
    // Keeps a copy of the rules and defaults. Does not validate them (load_config did).
    explicit ProcessingRules(ProcessingConfig config);

    // The decision for a series (see the file comment). A rule's match keys must all match: coded_stain
    // equals (case-insensitively, as a glob) the code value or code meaning of one of the series' stains
    // (or one of its text stains); the descriptions are globs; calling_ae is compared exactly. Pure and
    // thread-safe.
    ProcessingDecision decide(const SeriesFacts& facts) const;

private:
    ProcessingConfig config_;
};

}  // namespace scalestain
