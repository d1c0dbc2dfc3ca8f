#include "dicom/core/stain_metadata.hpp"

#include <cmath>
#include <filesystem>
#include <optional>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/file_header.hpp"
#include "dicom/core/stain_metadata_item.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

using dcmtk::check_internal;
using dcmtk::Code;

enum Element : Uint16 {
    kPreset = 0x01,
    kChannelNames = 0x02,
    kOdVectors = 0x03,
    kTargetChannel = 0x04,
    kOdBackground = 0x05,
    kOdFull = 0x06,
    kStartLevel = 0x07,
    kStartSpacing = 0x08,
    kMagnification = 0x09,
    kSoftwareVersion = 0x0A,
    kSensitivity = 0x0B,
    kGateKind = 0x0C,
    kGateSize = 0x0D,
    kOdStrong = 0x0E,
    kVectorSource = 0x0F,
    kAnglesToPreset = 0x10,
    kFloorSource = 0x11,
};

const Uint16 kGroup = Uint16(kStainPrivateGroup);

DcmTag private_tag(Uint16 block, Element element, const DcmEVR vr) {
    return DcmTag(kGroup, Uint16((block << 8) | element), DcmVR(vr));
}

// The block number (0x10..0xFF) reserved for our creator in `item`, or 0 when there is none.
Uint16 find_block(DcmItem& item) {
    for (Uint16 block = 0x10; block <= 0xFF; ++block) {
        OFString creator;
        if (item.findAndGetOFString(DcmTagKey(kGroup, block), creator).good() && creator == kStainPrivateCreator)
            return block;
    }
    return 0;
}

Uint16 reserve_block(DcmItem& item) {
    if (Uint16 block = find_block(item)) return block;
    for (Uint16 block = 0x10; block <= 0xFF; ++block) {
        if (item.tagExists(DcmTagKey(kGroup, block))) continue;
        check_internal(item.putAndInsertString(DcmTag(kGroup, block, DcmVR(EVR_LO)), kStainPrivateCreator),
                       "reserving the private block");
        return block;
    }
    throw Error(ErrorCode::Unsupported,
                "private group 0099 has no free block for " + std::string(kStainPrivateCreator));
}

void require_text(const std::string& value, const char* field) {
    if (value.empty()) throw Error(ErrorCode::InvalidArgument, std::string("stain metadata: ") + field + " is empty");
    if (value.find('\\') != std::string::npos || value.size() > 64)
        throw Error(ErrorCode::InvalidArgument,
                    std::string("stain metadata: ") + field + " holds '\\' or exceeds 64 characters: " + value);
}

void require_finite(double value, const char* field) {
    if (!std::isfinite(value))
        throw Error(ErrorCode::InvalidArgument, std::string("stain metadata: ") + field + " is not finite");
}

[[noreturn]] void corrupt(const std::string& what) {
    throw Error(ErrorCode::CorruptData, "Scale Stain private block: " + what);
}

std::string get_text(DcmItem& item, Uint16 block, Element element, const char* field, bool multi = false) {
    OFString value;
    const DcmTagKey key(kGroup, Uint16((block << 8) | element));
    const OFCondition cond = multi ? item.findAndGetOFStringArray(key, value) : item.findAndGetOFString(key, value);
    if (cond.bad()) corrupt(std::string("missing ") + field);
    return value.c_str();
}

std::vector<double> get_doubles(DcmItem& item, Uint16 block, Element element, const char* field, unsigned long count) {
    const DcmTagKey key(kGroup, Uint16((block << 8) | element));
    DcmElement* found = nullptr;
    if (item.findAndGetElement(key, found).bad() || found == nullptr) corrupt(std::string("missing ") + field);
    if (found->getVM() != count)
        corrupt(std::string(field) + " holds " + std::to_string(found->getVM()) + " values, expected " +
                std::to_string(count));
    std::vector<double> values(count);
    for (unsigned long i = 0; i < count; ++i) {
        Float64 v = 0;
        if (found->getFloat64(v, i).bad()) corrupt(std::string(field) + " is not FD");
        values[i] = v;
    }
    return values;
}

int get_u16(DcmItem& item, Uint16 block, Element element, const char* field) {
    Uint16 value = 0;
    if (item.findAndGetUint16(DcmTagKey(kGroup, Uint16((block << 8) | element)), value).bad())
        corrupt(std::string("missing ") + field);
    return value;
}

// Stains of CID 8112 "Specimen Stains" under the channel names the presets use.
struct KnownStain {
    std::string_view channel;
    Code code;
};
constexpr KnownStain kCodedStains[] = {
    {"Hematoxylin", {"12710003", "SCT", "hematoxylin stain"}},
    {"Eosin", {"36879007", "SCT", "water soluble eosin stain"}},
    {"Giemsa", {"373646006", "SCT", "giemsa stain"}},
    {"Methyl Green", {"22021002", "SCT", "methyl green stain"}},
    {"Light Green", {"89139001", "SCT", "light green SF stain"}},
    {"Alcian Blue", {"4656000", "SCT", "alcian blue 8GX stain"}},
    {"PAS", {"255808002", "SCT", "periodic acid Schiff stain"}},
    {"Aniline Blue", {"406990003", "SCT", "aniline blue stain"}},
    {"Orange G", {"54221006", "SCT", "orange G stain"}},
    {"Methylene Blue", {"6725000", "SCT", "methylene blue stain"}},
    {"Carbol Fuchsin", {"406978000", "SCT", "carbol fuchsin stain"}},
    {"Feulgen", {"255797007", "SCT", "Feulgen reaction stain"}},
};

const Code kConceptProcessingType{"111701", "DCM", "Processing type"};
const Code kConceptSpecimenIdentifier{"121041", "DCM", "Specimen Identifier"};
const Code kConceptUsingSubstance{"424361007", "SCT", "Using substance"};
const Code kStaining{"127790008", "SCT", "Staining"};

bool has_code(DcmItem& item, const DcmTagKey& sequence, const Code& code) {
    DcmItem* entry = nullptr;
    if (item.findAndGetSequenceItem(sequence, entry, 0).bad() || entry == nullptr) return false;
    OFString value, scheme;
    entry->findAndGetOFString(DCM_CodeValue, value);
    entry->findAndGetOFString(DCM_CodingSchemeDesignator, scheme);
    return std::string_view(value.c_str()) == code.value && std::string_view(scheme.c_str()) == code.scheme;
}

bool has_staining_step(DcmItem& specimen) {
    DcmSequenceOfItems* steps = nullptr;
    if (specimen.findAndGetSequence(DCM_SpecimenPreparationSequence, steps).bad() || steps == nullptr) return false;
    for (unsigned long s = 0; s < steps->card(); ++s) {
        DcmSequenceOfItems* rows = nullptr;
        if (steps->getItem(s)->findAndGetSequence(DCM_SpecimenPreparationStepContentItemSequence, rows).bad() ||
            rows == nullptr)
            continue;
        for (unsigned long r = 0; r < rows->card(); ++r) {
            DcmItem* row = rows->getItem(r);
            if (has_code(*row, DCM_ConceptNameCodeSequence, kConceptProcessingType) &&
                has_code(*row, DCM_ConceptCodeSequence, kStaining))
                return true;
        }
    }
    return false;
}

DcmItem& append_row(DcmItem& step, std::string_view value_type, const Code& concept_name) {
    DcmItem& row = dcmtk::append_item(step, DCM_SpecimenPreparationStepContentItemSequence);
    dcmtk::put(row, DCM_ValueType, value_type);
    dcmtk::append_code(row, DCM_ConceptNameCodeSequence, concept_name);
    return row;
}

}  // namespace

void validate_stain_metadata(const StainMetadata& m) {
    require_text(m.preset, "preset");
    for (const std::string& name : m.channel_names) require_text(name, "channel name");
    require_text(m.software_version, "software version");
    require_text(m.sensitivity_label, "sensitivity label");
    if (m.target_channel < 0 || m.target_channel > 2)
        throw Error(ErrorCode::InvalidArgument,
                    "stain metadata: target channel " + std::to_string(m.target_channel) + " is not in [0, 3)");
    for (const Vec3& row : m.od_vectors)
        for (double v : row) require_finite(v, "OD vector component");
    require_finite(m.od_background, "od_background");
    require_finite(m.od_full, "od_full");
    if (!(m.od_full > m.od_background))
        throw Error(ErrorCode::InvalidArgument, "stain metadata: od_full must exceed od_background");
    if (!(m.start_pixel_spacing_row_mm > 0) || !(m.start_pixel_spacing_column_mm > 0) ||
        !std::isfinite(m.start_pixel_spacing_row_mm) || !std::isfinite(m.start_pixel_spacing_column_mm))
        throw Error(ErrorCode::InvalidArgument, "stain metadata: start level pixel spacing must be positive");
    if (m.start_level < 0 || m.start_level > 0xFFFF)
        throw Error(ErrorCode::InvalidArgument, "stain metadata: start level out of range");
    if (m.nominal_magnification && !(*m.nominal_magnification > 0 && std::isfinite(*m.nominal_magnification)))
        throw Error(ErrorCode::InvalidArgument, "stain metadata: nominal magnification must be positive");
    if (m.gate_kind == GateKind::Median) {
        require_finite(m.od_strong, "od_strong");
        if (m.gate_size < 3 || m.gate_size > 9 || m.gate_size % 2 == 0)
            throw Error(ErrorCode::InvalidArgument, "stain metadata: gate size must be odd in 3..9");
        if (!(m.od_background < m.od_strong && m.od_strong < m.od_full))
            throw Error(ErrorCode::InvalidArgument, "stain metadata: od_strong must lie within the OD range");
    }
    if (m.vector_source.empty() != m.floor_source.empty())
        throw Error(ErrorCode::InvalidArgument, "stain metadata: vector and floor sources go together");
    if (!m.vector_source.empty()) {
        if (m.vector_source != "preset" && m.vector_source != "estimated")
            throw Error(ErrorCode::InvalidArgument, "stain metadata: vector source must be preset or estimated");
        if (m.floor_source != "fixed" && m.floor_source != "estimated")
            throw Error(ErrorCode::InvalidArgument, "stain metadata: floor source must be fixed or estimated");
        for (double a : m.angles_to_preset) require_finite(a, "angle to the preset");
    }
}

void put_stain_metadata(DcmItem& item, const StainMetadata& m) {
    validate_stain_metadata(m);
    const Uint16 block = reserve_block(item);
    auto put_text = [&](Element e, const std::string& value) {
        check_internal(item.putAndInsertOFStringArray(private_tag(block, e, EVR_LO), value.c_str()),
                       "writing stain metadata");
    };
    auto put_doubles = [&](Element e, const std::vector<double>& values) {
        check_internal(item.putAndInsertFloat64Array(private_tag(block, e, EVR_FD), values.data(), values.size()),
                       "writing stain metadata");
    };
    put_text(kPreset, m.preset);
    put_text(kChannelNames, m.channel_names[0] + "\\" + m.channel_names[1] + "\\" + m.channel_names[2]);
    std::vector<double> od;
    for (const Vec3& row : m.od_vectors) od.insert(od.end(), row.begin(), row.end());
    put_doubles(kOdVectors, od);
    check_internal(item.putAndInsertUint16(private_tag(block, kTargetChannel, EVR_US), Uint16(m.target_channel)),
                   "writing stain metadata");
    put_doubles(kOdBackground, {m.od_background});
    put_doubles(kOdFull, {m.od_full});
    check_internal(item.putAndInsertUint16(private_tag(block, kStartLevel, EVR_US), Uint16(m.start_level)),
                   "writing stain metadata");
    put_doubles(kStartSpacing, {m.start_pixel_spacing_row_mm, m.start_pixel_spacing_column_mm});
    if (m.nominal_magnification) put_doubles(kMagnification, {*m.nominal_magnification});
    put_text(kSoftwareVersion, m.software_version);
    put_text(kSensitivity, m.sensitivity_label);
    if (m.gate_kind != GateKind::None) {
        put_text(kGateKind, std::string(gate_kind_name(m.gate_kind)));
        check_internal(item.putAndInsertUint16(private_tag(block, kGateSize, EVR_US), Uint16(m.gate_size)),
                       "writing stain metadata");
        put_doubles(kOdStrong, {m.od_strong});
    }
    if (!m.vector_source.empty()) {
        put_text(kVectorSource, m.vector_source);
        put_doubles(kAnglesToPreset, {m.angles_to_preset[0], m.angles_to_preset[1]});
        put_text(kFloorSource, m.floor_source);
    }
}

StainMetadata get_stain_metadata(DcmItem& item) {
    const Uint16 block = find_block(item);
    if (block == 0) throw Error(ErrorCode::NotFound, std::string("no ") + kStainPrivateCreator + " private block");
    StainMetadata m;
    m.preset = get_text(item, block, kPreset, "preset");
    const std::string names = get_text(item, block, kChannelNames, "channel names", true);
    const std::size_t first = names.find('\\');
    const std::size_t second = first == std::string::npos ? first : names.find('\\', first + 1);
    if (second == std::string::npos || names.find('\\', second + 1) != std::string::npos)
        corrupt("channel names must hold 3 values: " + names);
    m.channel_names = {names.substr(0, first), names.substr(first + 1, second - first - 1), names.substr(second + 1)};
    const std::vector<double> od = get_doubles(item, block, kOdVectors, "OD vectors", 9);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) m.od_vectors[r][c] = od[std::size_t(3 * r + c)];
    m.target_channel = get_u16(item, block, kTargetChannel, "target channel");
    if (m.target_channel > 2) corrupt("target channel " + std::to_string(m.target_channel) + " is not in [0, 3)");
    m.od_background = get_doubles(item, block, kOdBackground, "od_background", 1)[0];
    m.od_full = get_doubles(item, block, kOdFull, "od_full", 1)[0];
    m.start_level = get_u16(item, block, kStartLevel, "start level");
    const std::vector<double> spacing = get_doubles(item, block, kStartSpacing, "start level pixel spacing", 2);
    m.start_pixel_spacing_row_mm = spacing[0];
    m.start_pixel_spacing_column_mm = spacing[1];
    if (item.tagExists(DcmTagKey(kGroup, Uint16((block << 8) | kMagnification))))
        m.nominal_magnification = get_doubles(item, block, kMagnification, "nominal magnification", 1)[0];
    m.software_version = get_text(item, block, kSoftwareVersion, "software version");
    m.sensitivity_label = get_text(item, block, kSensitivity, "sensitivity label");
    // Instances written before the gate existed carry none of its elements: no gate.
    if (item.tagExists(DcmTagKey(kGroup, Uint16((block << 8) | kGateKind)))) {
        const std::string kind = get_text(item, block, kGateKind, "gate kind");
        const std::optional<GateKind> parsed = parse_gate_kind(kind);
        if (!parsed) corrupt("unknown gate kind " + kind);
        m.gate_kind = *parsed;
        m.gate_size = get_u16(item, block, kGateSize, "gate size");
        m.od_strong = get_doubles(item, block, kOdStrong, "od_strong", 1)[0];
    }
    // Instances of conversions without an estimate (and those before estimates existed) carry none.
    if (item.tagExists(DcmTagKey(kGroup, Uint16((block << 8) | kVectorSource)))) {
        m.vector_source = get_text(item, block, kVectorSource, "vector source");
        const std::vector<double> angles = get_doubles(item, block, kAnglesToPreset, "angles to the preset", 2);
        m.angles_to_preset = {angles[0], angles[1]};
        m.floor_source = get_text(item, block, kFloorSource, "floor source");
        if ((m.vector_source != "preset" && m.vector_source != "estimated") ||
            (m.floor_source != "fixed" && m.floor_source != "estimated"))
            corrupt("unknown vector or floor source " + m.vector_source + ", " + m.floor_source);
    }
    return m;
}

void append_staining_step(DcmItem& specimen, std::string_view specimen_identifier, const StainMetadata& m) {
    if (has_staining_step(specimen)) return;
    DcmItem& step = dcmtk::append_item(specimen, DCM_SpecimenPreparationSequence);
    dcmtk::put(append_row(step, "TEXT", kConceptSpecimenIdentifier), DCM_TextValue, specimen_identifier);
    dcmtk::append_code(append_row(step, "CODE", kConceptProcessingType), DCM_ConceptCodeSequence, kStaining);
    for (const std::string& name : m.channel_names) {
        if (stain_name_equals(name, kResidualChannel)) continue;
        append_stain_item(step, DCM_SpecimenPreparationStepContentItemSequence, kConceptUsingSubstance, name);
    }
}

void append_stain_item(DcmItem& item, const DcmTagKey& sequence, const dcmtk::Code& concept_name,
                       std::string_view stain_name) {
    const KnownStain* known = nullptr;
    for (const KnownStain& k : kCodedStains)
        if (stain_name_equals(stain_name, k.channel)) known = &k;
    DcmItem& row = dcmtk::append_item(item, sequence);
    dcmtk::put(row, DCM_ValueType, known ? "CODE" : "TEXT");
    dcmtk::append_code(row, DCM_ConceptNameCodeSequence, concept_name);
    if (known != nullptr) dcmtk::append_code(row, DCM_ConceptCodeSequence, known->code);
    else dcmtk::put(row, DCM_TextValue, stain_name);
}

StainMetadata read_stain_metadata(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw Error(ErrorCode::NotFound, "no such file: " + path);
    // Reading stops before Pixel Data: the private block precedes it, and parsing the pixel items of a
    // large encapsulated slide would read the whole file.
    const FileHeader header = read_file_header(path);
    try {
        return get_stain_metadata(*header.file->getDataset());
    } catch (const Error& e) {
        throw Error(e.code(), path + ": " + e.what());
    }
}

}  // namespace scalestain
