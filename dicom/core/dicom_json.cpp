#include "dicom/core/dicom_json.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcsequen.h>
#include <dcmtk/dcmdata/dcvr.h>
#include <dcmtk/ofstd/ofstd.h>
#include <dcmtk/dcmdata/dctag.h>

#include "dicom/core/dcmtk_util.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

using nlohmann::ordered_json;

// Values larger than this stay in the file until written out (DCMTK reads them on demand): Pixel Data is
// never written, so its fragments are never read.
constexpr Uint32 kMaxReadLength = 4096;

std::string hex8(std::uint16_t group, std::uint16_t element) {
    static const char* digits = "0123456789ABCDEF";
    std::string out(8, '0');
    const std::uint32_t tag = (std::uint32_t(group) << 16) | element;
    for (int i = 0; i < 8; ++i) out[std::size_t(i)] = digits[(tag >> (28 - 4 * i)) & 0xF];
    return out;
}

ordered_json item_json(DcmItem& item);

// A PN value (PS3.18 F.2.2): its component groups, those that are not empty.
ordered_json person_name(const std::string& value) {
    static constexpr const char* kGroups[] = {"Alphabetic", "Ideographic", "Phonetic"};
    ordered_json out = ordered_json::object();
    std::size_t start = 0;
    for (const char* group : kGroups) {
        const std::size_t end = std::min(value.find('=', start), value.size());
        if (end > start) out[group] = value.substr(start, end - start);
        if (end >= value.size()) break;
        start = end + 1;
    }
    return out;
}

// An IS or DS value as a JSON number; a value that is no number stays the text it is.
ordered_json decimal(const std::string& value, bool integer) {
    const char* first = value.data() + (!value.empty() && value[0] == '+');
    const char* last = value.data() + value.size();
    if (integer) {
        std::int64_t n = 0;
        if (const auto [end, ec] = std::from_chars(first, last, n); ec == std::errc{} && end == last) return n;
    } else {
        double d = 0;
        if (const auto [end, ec] = std::from_chars(first, last, d);
            ec == std::errc{} && end == last && std::isfinite(d))
            return d;
    }
    return value;
}

// An FL value with the 9 significant digits that tell every float apart (FLT_DECIMAL_DIG), as DCMTK's own
// writer has always given it (0.0249499995); the double of the float itself would print 17 digits.
ordered_json float_number(float value) {
    char text[32];
    const int n = std::snprintf(text, sizeof text, "%.9g", double(value));
    double d = 0;
    std::from_chars(text, text + n, d);
    return d;
}

template <typename T, typename Get>
void numbers(ordered_json& values, DcmElement& e, Get get) {
    for (unsigned long i = 0; i < e.getVM(); ++i) {
        T v{};
        if ((e.*get)(v, i).bad()) break;
        values.push_back(v);
    }
}

// The "Value" array of a value of VR `vr` (strings, PN, numbers, tags), empty when it has none.
ordered_json values_of(DcmElement& e, DcmEVR vr) {
    ordered_json values = ordered_json::array();
    switch (vr) {
        case EVR_US:
            numbers<Uint16>(values, e, &DcmElement::getUint16);
            return values;
        case EVR_SS:
            numbers<Sint16>(values, e, &DcmElement::getSint16);
            return values;
        case EVR_UL:
            numbers<Uint32>(values, e, &DcmElement::getUint32);
            return values;
        case EVR_SL:
            numbers<Sint32>(values, e, &DcmElement::getSint32);
            return values;
        case EVR_UV:
            numbers<Uint64>(values, e, &DcmElement::getUint64);
            return values;
        case EVR_SV:
            numbers<Sint64>(values, e, &DcmElement::getSint64);
            return values;
        case EVR_FL:
            for (unsigned long i = 0; i < e.getVM(); ++i) {
                Float32 v = 0;
                if (e.getFloat32(v, i).bad()) break;
                values.push_back(float_number(v));
            }
            return values;
        case EVR_FD:
            numbers<Float64>(values, e, &DcmElement::getFloat64);
            return values;
        case EVR_AT:
            for (unsigned long i = 0; i < e.getVM(); ++i) {
                DcmTagKey key;
                if (e.getTagVal(key, i).bad()) break;
                values.push_back(hex8(key.getGroup(), key.getElement()));
            }
            return values;
        default:
            break;
    }
    for (unsigned long i = 0; i < e.getVM(); ++i) {
        OFString text;
        if (e.getOFString(text, i, OFTrue).bad()) break;
        const std::string value(text.c_str(), text.length());
        if (value.empty()) values.push_back(nullptr);  // an empty value among others (PS3.18 F.2.5)
        else if (vr == EVR_PN) values.push_back(person_name(value));
        else if (vr == EVR_IS || vr == EVR_DS) values.push_back(decimal(value, vr == EVR_IS));
        else values.push_back(value);
    }
    return values;
}

bool is_binary(DcmEVR vr) {
    return vr == EVR_OB || vr == EVR_OW || vr == EVR_OF || vr == EVR_OD || vr == EVR_OL || vr == EVR_OV || vr == EVR_UN;
}

// One attribute: {"vr": ..., "Value": [...]} or {"vr": ..., "InlineBinary": ...}; no value, no member.
ordered_json element_json(DcmElement& e) {
    // The VR as written to a file: DCMTK's internal ones ("ox", "xs", ...) become OB, US, ...
    const DcmEVR vr = DcmVR(e.getVR()).getValidEVR();
    ordered_json out = {{"vr", DcmVR(vr).getValidVRName()}};
    if (e.ident() == EVR_SQ) {
        auto& sequence = static_cast<DcmSequenceOfItems&>(e);
        ordered_json items = ordered_json::array();
        for (unsigned long i = 0; i < sequence.card(); ++i) items.push_back(item_json(*sequence.getItem(i)));
        if (!items.empty()) out["Value"] = std::move(items);
    } else if (e.getLength() == 0) {
        // present without a value
    } else if (is_binary(vr)) {
        // Nested encapsulated pixel data (an icon's) has no bytes of its own to give: it goes without a value.
        std::vector<unsigned char> bytes(e.getLength());
        if (e.getPartialValue(bytes.data(), 0, Uint32(bytes.size()), nullptr, EBO_LittleEndian).good()) {
            OFString base64;
            OFStandard::encodeBase64(bytes.data(), bytes.size(), base64);
            out["InlineBinary"] = std::string(base64.c_str(), base64.length());
        }
    } else if (ordered_json values = values_of(e, vr); !values.empty()) {
        out["Value"] = std::move(values);
    }
    return out;
}

ordered_json item_json(DcmItem& item) {
    ordered_json out = ordered_json::object();
    for (unsigned long i = 0; i < item.card(); ++i) {
        DcmElement* e = item.getElement(i);
        const DcmTag& tag = e->getTag();
        out[hex8(tag.getGroup(), tag.getElement())] = element_json(*e);
    }
    return out;
}

}  // namespace

std::optional<DictionaryTag> dictionary_tag(std::string_view keyword_or_hex) {
    dcmtk::init_once();
    if (keyword_or_hex.size() == 8 && std::all_of(keyword_or_hex.begin(), keyword_or_hex.end(), [](char c) {
            return std::isxdigit(static_cast<unsigned char>(c));
        })) {
        std::uint32_t tag = 0;
        std::from_chars(keyword_or_hex.data(), keyword_or_hex.data() + 8, tag, 16);
        DcmTag t(std::uint16_t(tag >> 16), std::uint16_t(tag & 0xFFFF));
        std::string vr = t.getVR().getValidVRName();
        return DictionaryTag{t.getGroup(), t.getElement(), vr == "??" ? std::string("UN") : vr};
    }
    if (keyword_or_hex.empty()) return std::nullopt;
    DcmTag t;
    const std::string keyword(keyword_or_hex);
    if (DcmTag::findTagFromName(keyword.c_str(), t).bad()) return std::nullopt;
    // findTagFromName also takes "gggg,eeee"; only keywords are meant here.
    if (keyword.find(',') != std::string::npos) return std::nullopt;
    return DictionaryTag{t.getGroup(), t.getElement(), t.getVR().getValidVRName()};
}

ordered_json dicom_json_object(const std::vector<JsonAttribute>& attributes) {
    dcmtk::init_once();
    DcmDataset ds;
    for (const JsonAttribute& a : attributes) {
        const DcmTag tag(a.group, a.element, DcmVR(a.vr.c_str()));
        DcmElement* element = DcmItem::newDicomElement(tag);
        if (!element)
            throw Error(ErrorCode::InvalidArgument,
                        "attribute (" + hex8(a.group, a.element) + ") of VR " + a.vr + " cannot be represented");
        if (!a.value.empty() && element->putString(a.value.c_str()).bad()) {
            delete element;
            throw Error(ErrorCode::InvalidArgument,
                        "value '" + a.value + "' of (" + hex8(a.group, a.element) + ") is no " + a.vr);
        }
        if (ds.insert(element, OFTrue).bad()) {
            delete element;
            throw Error(ErrorCode::Internal, "cannot insert attribute " + hex8(a.group, a.element));
        }
    }
    return item_json(ds);
}

ordered_json dicom_json_of_file(const std::string& path, const std::string& pixel_data_uri) {
    dcmtk::init_once();
    DcmFileFormat file;
    const OFCondition loaded = file.loadFile(path.c_str(), EXS_Unknown, EGL_noChange, kMaxReadLength, ERM_autoDetect);
    if (loaded.bad()) {
        const bool missing = loaded == EC_InvalidFilename || !std::filesystem::exists(path);
        throw Error(missing ? ErrorCode::Io : ErrorCode::CorruptData, path + ": " + loaded.text());
    }
    DcmDataset& ds = *file.getDataset();
    // Pixel Data goes out as a reference only: take it out of the data set before writing (unread).
    ordered_json pixels = ordered_json::object();
    for (const DcmTagKey& key : {DCM_PixelData, DCM_FloatPixelData, DCM_DoubleFloatPixelData}) {
        DcmElement* element = ds.remove(key);
        if (!element) continue;
        std::string vr = key == DCM_FloatPixelData ? "OF" : key == DCM_DoubleFloatPixelData ? "OD" : "OB";
        if (key == DCM_PixelData && element->getVR() == EVR_OW) vr = "OW";
        pixels[hex8(key.getGroup(), key.getElement())] = {{"vr", vr}, {"BulkDataURI", pixel_data_uri}};
        delete element;
    }
    ordered_json out = item_json(ds);
    for (auto& [tag, value] : pixels.items()) out[tag] = std::move(value);
    return out;
}

}  // namespace scalestain
