// The one mapping from scalestain::ErrorCode to the DIMSE status a peer sees, and the status values the
// network code uses by name. Every DIMSE response the server sends for a failure goes through
// store_failure_status() or query_failure_status(), so that a given error always looks the same on the wire.
#pragma once

#include <cstdint>
#include <string_view>

#include "dicom/core/invalid_instance.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

struct DimseStatus {
    std::uint16_t code = 0;
    std::string_view meaning;  // PS3.4 / PS3.7 wording, for logs and error comments
};

namespace dimse {
inline constexpr std::uint16_t kSuccess = 0x0000;
inline constexpr std::uint16_t kPending = 0xFF00;                            // PS3.4 C.4.1.1.4: more matches follow
inline constexpr std::uint16_t kCancel = 0xFE00;                             // PS3.4 C.4.1.1.4: matching terminated
inline constexpr std::uint16_t kProcessingFailure = 0x0110;                  // PS3.7 C.4.1
inline constexpr std::uint16_t kDuplicateSopInstance = 0x0111;               // PS3.7 C.5.8 (a Failure)
inline constexpr std::uint16_t kSopClassNotSupported = 0x0122;               // PS3.7 C.4.2
inline constexpr std::uint16_t kOutOfResources = 0xA700;                     // PS3.4 B.2.3 / C.4.1.1.4
inline constexpr std::uint16_t kUnableToPerformSubOperations = 0xA702;       // PS3.4 C.4.2.1.5, C.4.3.1.4
inline constexpr std::uint16_t kMoveDestinationUnknown = 0xA801;             // PS3.4 C.4.2.1.5
inline constexpr std::uint16_t kSubOperationsCompleteWithFailures = 0xB000;  // PS3.4 C.4.2.1.5, C.4.3.1.4
inline constexpr std::uint16_t kDataSetMismatch = 0xA900;                    // PS3.4 B.2.3 (C-STORE), C.4 (identifier)
inline constexpr std::uint16_t kCannotUnderstand = 0xC000;                   // PS3.4 B.2.3; C.4: "unable to process"
}  // namespace dimse

// The C-STORE response status for a store that failed with `code` (PS3.4 Annex B.2.3). Thread-safe.
DimseStatus store_failure_status(ErrorCode code) noexcept;

// The C-STORE (and STOW-RS Failure Reason, PS3.18 10.5.3) status for an instance refused at intake:
// IodViolation 0xA900 "Data Set does not match SOP Class", CannotUnderstand 0xC000 "Cannot understand",
// Unsupported 0x0122 "SOP Class not supported" (PS3.4 B.2.3, PS3.7 C.4.2). Thread-safe.
DimseStatus store_refusal_status(InstanceFault fault) noexcept;

// The status of anything a C-STORE or STOW-RS intake threw: store_refusal_status for an InvalidInstance,
// store_failure_status of its code for another Error, of Internal for any other exception. Thread-safe.
DimseStatus store_status_of(const std::exception& e) noexcept;

// The C-FIND / C-MOVE / C-GET response status for a query or retrieve that failed with `code`
// (PS3.4 Annex C.4). Thread-safe.
DimseStatus query_failure_status(ErrorCode code) noexcept;

// The PS3.4/PS3.7 meaning of a status a peer returned (for reports of outgoing stores); "Unknown status"
// for a code not listed. Thread-safe.
std::string_view dimse_status_meaning(std::uint16_t code) noexcept;

// PS3.7 C: 0x0000 is success, 0x0001 and 0xBxxx are warnings; Pending (0xFF00/0xFF01) and Cancel are neither.
bool is_dimse_success(std::uint16_t code) noexcept;
bool is_dimse_warning(std::uint16_t code) noexcept;

}  // namespace scalestain
