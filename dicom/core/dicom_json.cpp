#include "dicom/core/dicom_json.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <filesystem>
#include <memory>
#include <sstream>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcjson.h>
#include <dcmtk/dcmdata/dctag.h>

#include "dicom/core/dcmtk_util.hpp"
#include "pipeline/base/error.hpp"
#include "pipeline/base/json_quote.hpp"

namespace scalestain {
namespace {

// Values larger than this stay in the file until written out (DCMTK reads them on demand): Pixel Data is
// never written, so its fragments are never read.
constexpr Uint32 kMaxReadLength = 4096;

std::string write_json(DcmItem& item) {
    DcmJsonFormatCompact format(OFFalse);
    std::ostringstream out;
    dcmtk::check(item.writeJsonExt(out, format, OFFalse, OFFalse), "writing DICOM JSON", ErrorCode::Io);
    return out.str();
}

std::string hex8(std::uint16_t group, std::uint16_t element) {
    static const char* digits = "0123456789ABCDEF";
    std::string out(8, '0');
    const std::uint32_t tag = (std::uint32_t(group) << 16) | element;
    for (int i = 0; i < 8; ++i) out[std::size_t(i)] = digits[(tag >> (28 - 4 * i)) & 0xF];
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

std::string dicom_json_object(const std::vector<JsonAttribute>& attributes) {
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
    return "{" + write_json(ds) + "}";
}

std::string dicom_json_of_file(const std::string& path, const std::string& pixel_data_uri) {
    dcmtk::init_once();
    DcmFileFormat file;
    const OFCondition loaded = file.loadFile(path.c_str(), EXS_Unknown, EGL_noChange, kMaxReadLength, ERM_autoDetect);
    if (loaded.bad()) {
        const bool missing = loaded == EC_InvalidFilename || !std::filesystem::exists(path);
        throw Error(missing ? ErrorCode::Io : ErrorCode::CorruptData, path + ": " + loaded.text());
    }
    DcmDataset& ds = *file.getDataset();
    // Pixel Data goes out as a reference only: take it out of the data set before writing (unread).
    std::string pixel_json;
    for (const DcmTagKey& key : {DCM_PixelData, DCM_FloatPixelData, DCM_DoubleFloatPixelData}) {
        DcmElement* element = ds.remove(key);
        if (!element) continue;
        std::string vr = key == DCM_FloatPixelData ? "OF" : key == DCM_DoubleFloatPixelData ? "OD" : "OB";
        if (key == DCM_PixelData && element->getVR() == EVR_OW) vr = "OW";
        pixel_json += "," + json_quote(hex8(key.getGroup(), key.getElement())) + ":{\"vr\":" + json_quote(vr) +
                      ",\"BulkDataURI\":" + json_quote(pixel_data_uri) + "}";
        delete element;
    }
    std::string body = write_json(ds);
    if (body.empty() && !pixel_json.empty()) pixel_json.erase(0, 1);
    return "{" + body + pixel_json + "}";
}

}  // namespace scalestain
