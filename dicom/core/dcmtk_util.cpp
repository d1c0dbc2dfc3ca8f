#include "dicom/core/dcmtk_util.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <mutex>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcrledrg.h>
#include <dcmtk/dcmdata/dcsequen.h>
#include <dcmtk/dcmjpeg/djdecode.h>
#include <dcmtk/dcmjpls/djdecode.h>
#include <dcmtk/oflog/oflog.h>

namespace scalestain::dcmtk {

void check(const OFCondition& cond, std::string_view context, ErrorCode code) {
    if (cond.good()) return;
    throw Error(code, std::string(context) + ": " + cond.text());
}

void check_internal(const OFCondition& cond, std::string_view what) { check(cond, what, ErrorCode::Internal); }

void init_once() {
    static std::once_flag flag;
    std::call_once(flag, [] {
        // DCMTK reports on stderr every lenient-reading detail and every refused file; the reader and the
        // services report what matters themselves, in one line naming the file, so only DCMTK's fatal
        // messages remain.
        OFLog::configure(OFLogger::FATAL_LOG_LEVEL);
        // DCMTK leaves Nagle's algorithm on unless TCP_NODELAY says otherwise, and reads that variable for
        // every association. With it on, the last segment of each C-STORE waits for the peer's delayed ACK:
        // about 45 ms per instance, most of the time it took to deliver a pyramid's small levels. An
        // operator's own TCP_NODELAY is kept (overwrite = 0). glibc never frees an environment array, so a
        // concurrent getenv still reads a valid one.
        ::setenv("TCP_NODELAY", "1", 0);
        DJDecoderRegistration::registerCodecs();
        DJLSDecoderRegistration::registerCodecs();
        DcmRLEDecoderRegistration::registerCodecs();
    });
}

std::string get_string(DcmItem& item, const DcmTagKey& tag, unsigned long index) {
    OFString value;
    if (item.findAndGetOFString(tag, value, index).bad()) return {};
    std::string s(value.c_str());
    const auto first = s.find_first_not_of(" \0", 0, 2);
    if (first == std::string::npos) return {};
    const auto last = s.find_last_not_of(" \0", std::string::npos, 2);
    return s.substr(first, last - first + 1);
}

std::string get_uid(DcmItem& item, const DcmTagKey& tag) {
    DcmElement* element = nullptr;
    if (item.findAndGetElement(tag, element).bad() || element == nullptr) return {};
    const Uint32 length = element->getLengthField();
    if (length == 0 || length == DCM_UndefinedLength) return {};
    // 66 bytes tell an over-long UID (64 characters and a pad) without reading a huge value.
    std::string raw(std::min<Uint32>(length, 66), '\0');
    // The bytes as stored: getPartialValue copies the value without DCMTK's string normalisation.
    if (element->getPartialValue(raw.data(), 0, Uint32(raw.size())).bad()) return {};
    if (raw.back() == '\0' || raw.back() == ' ') raw.pop_back();
    return raw;
}

namespace {

// The element holding value `index` of `tag`, or nullptr.
DcmElement* find_value(DcmItem& item, const DcmTagKey& tag, unsigned long index) {
    DcmElement* element = nullptr;
    if (item.findAndGetElement(tag, element).bad() || element == nullptr || element->getVM() <= index) return nullptr;
    return element;
}

// Value `index` of a text VR (IS, DS, and odd VRs written by non-conforming tools) parsed by `parse`
// (std::stol, std::stod); nullopt when it is not a number.
template <class T, class Parse>
std::optional<T> parse_text(DcmElement& element, unsigned long index, Parse parse) {
    OFString text;
    if (element.getOFString(text, index).bad()) return std::nullopt;
    try {
        std::size_t used = 0;
        const T v = parse(std::string(text.c_str()), &used);
        if (used > 0) return v;
    } catch (const std::exception&) {}
    return std::nullopt;
}

}  // namespace

std::optional<long> get_int(DcmItem& item, const DcmTagKey& tag, unsigned long index) {
    DcmElement* element = find_value(item, tag, index);
    if (element == nullptr) return std::nullopt;
    switch (element->ident()) {
        case EVR_US: {
            Uint16 v;
            if (element->getUint16(v, index).good()) return long(v);
            break;
        }
        case EVR_SS: {
            Sint16 v;
            if (element->getSint16(v, index).good()) return long(v);
            break;
        }
        case EVR_UL: {
            Uint32 v;
            if (element->getUint32(v, index).good()) return long(v);
            break;
        }
        case EVR_SL: {
            Sint32 v;
            if (element->getSint32(v, index).good()) return long(v);
            break;
        }
        default:
            return parse_text<long>(*element, index,
                                    [](const std::string& t, std::size_t* used) { return std::stol(t, used); });
    }
    return std::nullopt;
}

std::optional<double> get_double(DcmItem& item, const DcmTagKey& tag, unsigned long index) {
    DcmElement* element = find_value(item, tag, index);
    if (element == nullptr) return std::nullopt;
    switch (element->ident()) {
        case EVR_FL: {
            Float32 v;
            if (element->getFloat32(v, index).good()) return double(v);
            break;
        }
        case EVR_FD: {
            Float64 v;
            if (element->getFloat64(v, index).good()) return double(v);
            break;
        }
        default:
            return parse_text<double>(*element, index,
                                      [](const std::string& t, std::size_t* used) { return std::stod(t, used); });
    }
    return std::nullopt;
}

DcmItem* get_item(DcmItem& item, const DcmTagKey& tag, unsigned long index) {
    DcmItem* found = nullptr;
    if (item.findAndGetSequenceItem(tag, found, int(index)).bad()) return nullptr;
    return found;
}

unsigned long count_items(DcmItem& item, const DcmTagKey& tag) {
    DcmSequenceOfItems* sequence = nullptr;
    if (item.findAndGetSequence(tag, sequence).bad() || sequence == nullptr) return 0;
    return sequence->card();
}

static std::string tag_name(const DcmTagKey& tag) { return tag.toString().c_str(); }

void put(DcmItem& item, const DcmTagKey& tag, std::string_view value) {
    check_internal(item.putAndInsertOFStringArray(tag, OFString(value.data(), value.size())),
                   "setting " + tag_name(tag));
}

void put_if_empty(DcmItem& item, const DcmTagKey& tag, std::string_view value) {
    OFString existing;
    if (item.findAndGetOFStringArray(tag, existing).good() && !existing.empty()) return;
    put(item, tag, value);
}

void put_u16(DcmItem& item, const DcmTagKey& tag, Uint16 value) {
    check_internal(item.putAndInsertUint16(tag, value), "setting " + tag_name(tag));
}

void put_u32(DcmItem& item, const DcmTagKey& tag, Uint32 value) {
    check_internal(item.putAndInsertUint32(tag, value), "setting " + tag_name(tag));
}

void ensure_sequence(DcmItem& item, const DcmTagKey& tag) {
    if (item.tagExists(tag)) return;
    check_internal(item.insertEmptyElement(tag), "creating " + tag_name(tag));
}

DcmItem& append_item(DcmItem& item, const DcmTagKey& tag) {
    DcmItem* created = nullptr;
    // Position -2 appends a new item at the end of the sequence (DCMTK convention).
    check_internal(item.findOrCreateSequenceItem(tag, created, -2), "appending an item to " + tag_name(tag));
    if (created == nullptr) throw Error(ErrorCode::Internal, "no item created in " + tag_name(tag));
    return *created;
}

void append_code(DcmItem& item, const DcmTagKey& tag, const Code& code) {
    DcmItem& entry = append_item(item, tag);
    put(entry, DCM_CodeValue, code.value);
    put(entry, DCM_CodingSchemeDesignator, code.scheme);
    put(entry, DCM_CodeMeaning, code.meaning);
}

std::string ds(double value) {
    if (!std::isfinite(value)) throw Error(ErrorCode::InvalidArgument, "a decimal string value is not finite");
    // Fewest significant digits (up to 15) that fit in 16 characters.
    char buffer[64];
    for (int digits = 15; digits > 0; --digits) {
        std::snprintf(buffer, sizeof buffer, "%.*g", digits, value);
        if (std::string_view(buffer).size() <= 16) return buffer;
    }
    return "0";
}

}  // namespace scalestain::dcmtk
