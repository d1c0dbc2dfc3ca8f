// Private helpers of the dicom/ module (not part of its public interface: this header includes DCMTK).
// They turn DCMTK's status values into scalestain::Error, make DCMTK's decoders available once per process,
// read attributes leniently (a missing or malformed value gives a default, never an exception) and fill
// the items this module writes. Every function is as thread-safe as the item it reads or writes.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcitem.h>
#include <dcmtk/dcmdata/dcsequen.h>
#include <dcmtk/dcmdata/dctagkey.h>
#include <dcmtk/ofstd/ofcond.h>

#include "pipeline/base/error.hpp"

namespace scalestain::dcmtk {

// Throws Error(code, "<context>: <DCMTK's text>") when `cond` is bad; returns otherwise.
void check(const OFCondition& cond, std::string_view context, ErrorCode code = ErrorCode::CorruptData);
// check() for a step that fails only through a bug here (a value this program built and puts into an item,
// an encoder fed by this program): Error(Internal) "<what>: <DCMTK's text>".
void check_internal(const OFCondition& cond, std::string_view what);

// Registers DCMTK's JPEG, JPEG-LS and RLE decoders and quietens DCMTK's own logging to errors only.
// Idempotent and thread-safe (std::call_once); the registrations live until the process exits.
void init_once();

// ---- Reading: lenient, never throws (except std::bad_alloc).

// Value `index` of a string attribute of `item` (not searched in sub-sequences), trimmed of padding;
// "" when absent or empty.
std::string get_string(DcmItem& item, const DcmTagKey& tag, unsigned long index = 0);
// A UI attribute's value exactly as it arrived, but for one trailing padding byte (NUL, or a space some
// writers use): DCMTK's readers drop spaces and stop at a NUL inside a UID, which would turn "1.2 3" into
// "1.23"; this keeps it "1.2 3" for is_valid_uid to refuse. "" when absent or empty.
std::string get_uid(DcmItem& item, const DcmTagKey& tag);
// Integer value of a US/UL/IS/SS/SL attribute; nullopt when absent or unparsable.
std::optional<long> get_int(DcmItem& item, const DcmTagKey& tag, unsigned long index = 0);
// Floating-point value of a DS/FL/FD attribute; nullopt when absent or unparsable.
std::optional<double> get_double(DcmItem& item, const DcmTagKey& tag, unsigned long index = 0);
// Item `index` of sequence `tag` in `item`; nullptr when the sequence is absent or shorter.
DcmItem* get_item(DcmItem& item, const DcmTagKey& tag, unsigned long index = 0);
// Number of items of sequence `tag`; 0 when absent.
unsigned long count_items(DcmItem& item, const DcmTagKey& tag);

// ---- Writing: each function throws Error(Internal) naming the attribute when DCMTK refuses a value.

// A coded concept (Code Value, Coding Scheme Designator, Code Meaning).
struct Code {
    std::string_view value;
    std::string_view scheme;
    std::string_view meaning;
};

// Sets a string attribute (any string VR, multiple values separated by '\').
void put(DcmItem& item, const DcmTagKey& tag, std::string_view value);
// Sets a string attribute only when it is absent or empty.
void put_if_empty(DcmItem& item, const DcmTagKey& tag, std::string_view value);
void put_u16(DcmItem& item, const DcmTagKey& tag, Uint16 value);
void put_u32(DcmItem& item, const DcmTagKey& tag, Uint32 value);
// Inserts an empty sequence (a Type 2 sequence with no items) unless the sequence is already present.
void ensure_sequence(DcmItem& item, const DcmTagKey& tag);
// Appends a new item to the sequence `tag` (created if absent) and returns it (owned by `item`).
DcmItem& append_item(DcmItem& item, const DcmTagKey& tag);
// Appends an item holding `code` to the code sequence `tag`.
void append_code(DcmItem& item, const DcmTagKey& tag, const Code& code);
// Decimal text of `value` for a DS attribute: at most 16 characters, enough digits to round-trip mm values.
// Throws Error(InvalidArgument) when `value` is not finite.
std::string ds(double value);

}  // namespace scalestain::dcmtk
