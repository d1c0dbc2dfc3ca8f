// Private to dicom/net (includes DCMTK): how the SCP answers a failure. One refusal type (a status and why),
// one catch chain that turns what a handler throws into a refusal through the status table of
// dimse_status.hpp, and the Error Comment that carries the reason to the peer.
#pragma once

#include <cstdint>
#include <exception>
#include <optional>
#include <string>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>

#include "dicom/net/dimse_status.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

// A request answered with a failure status: the status and why (for the Error Comment and the logs).
struct Refusal {
    std::uint16_t status = dimse::kProcessingFailure;
    std::string why;
};

// Runs `body`; returns nullopt when it returns, else the refusal for what it threw: an Error through
// `status_of` (store_failure_status or query_failure_status), an InvalidInstance through store_refusal_status,
// any other exception as ErrorCode::Internal.
template <typename Body>
std::optional<Refusal> refusal_of(Body&& body, DimseStatus (*status_of)(ErrorCode) noexcept) {
    try {
        body();
        return std::nullopt;
    } catch (const InvalidInstance& e) {
        // Refused at intake: the typed reason has its own status (dimse_status.hpp's store_refusal_status).
        return Refusal{store_refusal_status(e.problem().fault).code, e.what()};
    } catch (const Error& e) {
        return Refusal{status_of(e.code()).code, e.what()};
    } catch (const std::exception& e) {
        return Refusal{status_of(ErrorCode::Internal).code, e.what()};
    }
}

// (0000,0902) Error Comment holding `why` cut to the 64 characters of its LO value.
DcmDataset error_comment(const std::string& why);

}  // namespace scalestain
