#include "dicom/net/dimse_status.hpp"

namespace scalestain {
namespace {

struct Row {
    ErrorCode error;
    DimseStatus store;  // C-STORE, PS3.4 B.2.3
    DimseStatus query;  // C-FIND / C-MOVE / C-GET, PS3.4 C.4.1.1.4, C.4.2.1.5, C.4.3.1.4
};

// One row per ErrorCode. Why each choice:
// - ResourceExhausted (disk full, queue limit): 0xA700 "Refused: Out of Resources" in both services; the
//   peer is expected to retry later, which is right for a transient shortage.
// - Unavailable (storage read-only or not permitted, index busy or failing): 0xA700 too, for the same
//   reason: the request is fine and may succeed later.
// - CorruptData: for C-STORE 0xC000 "Error: Cannot understand" (the data set cannot be parsed); for a
//   query, 0xA900 "Identifier does not match SOP Class" (the identifier is unusable).
// - InvalidArgument: same as CorruptData: the request carries values that make no sense.
// - Unsupported: 0x0122 "Refused: SOP Class not supported" (PS3.7 C.4.2): well-formed input this
//   service does not handle.
// - Conflict (other content under a stored SOP Instance UID): 0x0111 "Duplicate SOP Instance" (PS3.7
//   C.5.8: "the SOP Instance UID ... was already allocated to another SOP Instance"), a Failure in the
//   Status Class table of PS3.7 C, so every SCU sees a refusal; PS3.4 B.2.3 has no C-STORE status of its
//   own for this, and A900 "Data Set does not match SOP Class" would blame the data set. STOW-RS answers
//   the same code as the part's Failure Reason (PS3.18 I.2.2 allows further codes). A query never
//   conflicts; the row is there for completeness.
// - NotFound, Io, Internal: 0x0110 "Processing failure" (PS3.7 C.4.1) for C-STORE; 0xC000 "Unable to
//   process" for queries. The peer cannot fix these; the log says what happened.
constexpr Row kTable[] = {
    {ErrorCode::ResourceExhausted,
     {dimse::kOutOfResources, "Refused: Out of Resources"},
     {dimse::kOutOfResources, "Refused: Out of Resources"}},
    {ErrorCode::Unavailable,
     {dimse::kOutOfResources, "Refused: Out of Resources"},
     {dimse::kOutOfResources, "Refused: Out of Resources"}},
    {ErrorCode::CorruptData,
     {dimse::kCannotUnderstand, "Error: Cannot understand"},
     {dimse::kDataSetMismatch, "Identifier does not match SOP Class"}},
    {ErrorCode::InvalidArgument,
     {dimse::kCannotUnderstand, "Error: Cannot understand"},
     {dimse::kDataSetMismatch, "Identifier does not match SOP Class"}},
    {ErrorCode::Unsupported,
     {dimse::kSopClassNotSupported, "Refused: SOP Class not supported"},
     {dimse::kSopClassNotSupported, "Refused: SOP Class not supported"}},
    {ErrorCode::Conflict,
     {dimse::kDuplicateSopInstance, "Duplicate SOP Instance"},
     {dimse::kCannotUnderstand, "Unable to process"}},
    {ErrorCode::NotFound,
     {dimse::kProcessingFailure, "Processing failure"},
     {dimse::kCannotUnderstand, "Unable to process"}},
    {ErrorCode::Io, {dimse::kProcessingFailure, "Processing failure"}, {dimse::kCannotUnderstand, "Unable to process"}},
    {ErrorCode::Internal,
     {dimse::kProcessingFailure, "Processing failure"},
     {dimse::kCannotUnderstand, "Unable to process"}},
};

const Row& row_of(ErrorCode code) noexcept {
    for (const Row& row : kTable)
        if (row.error == code) return row;
    return kTable[sizeof(kTable) / sizeof(kTable[0]) - 1];  // Internal: a code added without a row
}

}  // namespace

DimseStatus store_failure_status(ErrorCode code) noexcept { return row_of(code).store; }

DimseStatus query_failure_status(ErrorCode code) noexcept { return row_of(code).query; }

DimseStatus store_refusal_status(InstanceFault fault) noexcept {
    switch (fault) {
        case InstanceFault::IodViolation:
            return {dimse::kDataSetMismatch, "Error: Data Set does not match SOP Class"};
        case InstanceFault::CannotUnderstand:
            return {dimse::kCannotUnderstand, "Error: Cannot understand"};
        case InstanceFault::Unsupported:
            break;
    }
    return {dimse::kSopClassNotSupported, "Refused: SOP Class not supported"};
}

DimseStatus store_status_of(const std::exception& e) noexcept {
    if (const auto* invalid = dynamic_cast<const InvalidInstance*>(&e))
        return store_refusal_status(invalid->problem().fault);
    if (const auto* error = dynamic_cast<const Error*>(&e)) return store_failure_status(error->code());
    return store_failure_status(ErrorCode::Internal);
}

std::string_view dimse_status_meaning(std::uint16_t code) noexcept {
    switch (code) {
        case dimse::kSuccess:
            return "Success";
        case dimse::kPending:
            return "Pending";
        case 0xFF01:
            return "Pending (optional keys not supported)";
        case dimse::kCancel:
            return "Cancel";
        case 0x0001:
            return "Warning: requested optional attributes not supported";
        case dimse::kProcessingFailure:
            return "Processing failure";
        case dimse::kDuplicateSopInstance:
            return "Duplicate SOP instance";
        case 0x0117:
            return "Invalid SOP instance";
        case dimse::kSopClassNotSupported:
            return "Refused: SOP Class not supported";
        case 0x0124:
            return "Refused: Not authorized";
        case 0x0211:
            return "Unrecognized operation";
        case 0xA701:
            return "Refused: Out of Resources (number of matches)";
        case 0xA702:
            return "Refused: Out of Resources (sub-operations)";
        case dimse::kOutOfResources:
            return "Refused: Out of Resources";
        case dimse::kMoveDestinationUnknown:
            return "Refused: Move Destination unknown";
        case dimse::kDataSetMismatch:
            return "Error: Data Set does not match SOP Class";
        case 0xB000:
            return "Warning: Coercion of Data Elements";
        case 0xB006:
            return "Warning: Elements Discarded";
        case 0xB007:
            return "Warning: Data Set does not match SOP Class";
        case dimse::kCannotUnderstand:
            return "Error: Cannot understand";
        default:
            break;
    }
    if ((code & 0xFF00) == 0xA700) return "Refused: Out of Resources";
    if ((code & 0xF000) == 0xC000) return "Error: Cannot understand";
    if ((code & 0xF000) == 0xB000) return "Warning";
    return "Unknown status";
}

bool is_dimse_success(std::uint16_t code) noexcept { return code == dimse::kSuccess; }

bool is_dimse_warning(std::uint16_t code) noexcept { return code == 0x0001 || (code & 0xF000) == 0xB000; }

}  // namespace scalestain
