#include "dicom/core/lossy_history.hpp"

#include <algorithm>
#include <cstdlib>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcelem.h>

#include "dicom/core/dcmtk_util.hpp"

namespace scalestain {
namespace {

std::vector<std::string> values(DcmItem& item, const DcmTagKey& tag) {
    std::vector<std::string> result;
    DcmElement* element = nullptr;
    if (item.findAndGetElement(tag, element).bad() || element == nullptr) return result;
    for (unsigned long i = 0; i < element->getVM(); ++i) {
        OFString value;
        if (element->getOFString(value, i).good() && !value.empty()) result.emplace_back(value.c_str());
    }
    return result;
}

// An US or IS attribute as a number; 0 when absent.
long get_long(DcmItem& item, const DcmTagKey& tag) {
    if (Uint16 value = 0; item.findAndGetUint16(tag, value).good()) return value;
    if (OFString text; item.findAndGetOFString(tag, text).good()) return std::atol(text.c_str());
    return 0;
}

bool always_lossy(std::string_view uid) { return uid == "1.2.840.10008.1.2.4.50" || uid == "1.2.840.10008.1.2.4.51"; }

}  // namespace

std::string_view lossy_method_of_transfer_syntax(std::string_view uid) noexcept {
    if (always_lossy(uid)) return "ISO_10918_1";
    if (uid == "1.2.840.10008.1.2.4.81") return "ISO_14495_1";
    if (uid == "1.2.840.10008.1.2.4.91") return "ISO_15444_1";
    if (uid == "1.2.840.10008.1.2.4.203") return "ISO_15444_15";
    return {};
}

LossyHistory source_lossy_history(DcmItem& source, std::string_view transfer_syntax_uid, std::uint64_t file_bytes) {
    LossyHistory history;
    OFString flag;
    source.findAndGetOFString(DCM_LossyImageCompression, flag);
    history.lossy = flag == "01" || always_lossy(transfer_syntax_uid);
    if (!history.lossy) return history;
    history.methods = values(source, DCM_LossyImageCompressionMethod);
    history.ratios = values(source, DCM_LossyImageCompressionRatio);
    const std::string_view method = lossy_method_of_transfer_syntax(transfer_syntax_uid);
    if (history.methods.empty() && history.ratios.size() <= 1 && !method.empty()) history.methods.emplace_back(method);
    // A file no longer in its lossy syntax says nothing about the ratio its pixels went through.
    if (history.ratios.empty() && history.methods.size() <= 1 && !method.empty() && file_bytes > 0) {
        const long rows = get_long(source, DCM_Rows), columns = get_long(source, DCM_Columns);
        const long samples = get_long(source, DCM_SamplesPerPixel), bits = get_long(source, DCM_BitsAllocated);
        const long frames = std::max(get_long(source, DCM_NumberOfFrames), 1L);
        const double raw = double(rows) * double(columns) * double(samples) * double((bits + 7) / 8) * double(frames);
        if (raw > 0) history.ratios.push_back(dcmtk::ds(raw / double(file_bytes)));
    }
    return history;
}

}  // namespace scalestain
