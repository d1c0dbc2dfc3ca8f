// Why an instance is refused at intake, as a type: the fault decides the status the peer sees (one table,
// dicom/net/dimse_status.hpp's store_refusal_status), the attribute and detail make the Error Comment and
// the log line. Thrown as InvalidInstance, an Error whose code keeps exit codes and HTTP statuses right.
#pragma once

#include <string>

#include "pipeline/base/error.hpp"

namespace scalestain {

enum class InstanceFault {
    IodViolation,      // an attribute the IOD requires is absent or has a value the IOD does not allow
    CannotUnderstand,  // the encoding cannot be read as sent (pixel data vs transfer syntax or frame count)
    Unsupported,       // well-formed, but beyond what this service handles (palette colour, 16 bits, size)
};

struct InstanceProblem {
    InstanceFault fault = InstanceFault::IodViolation;
    std::string attribute;  // "Rows (0028,0010)", "Pixel Data (7FE0,0010)", ...
    std::string detail;     // "0 is outside 1..16384"

    // "<attribute>: <detail>": the attribute first, since an Error Comment keeps 64 characters.
    std::string message() const { return attribute + ": " + detail; }
};

// The ErrorCode of a fault: IodViolation -> InvalidArgument, CannotUnderstand -> CorruptData,
// Unsupported -> Unsupported.
constexpr ErrorCode error_code_of(InstanceFault fault) noexcept {
    switch (fault) {
        case InstanceFault::IodViolation:
            return ErrorCode::InvalidArgument;
        case InstanceFault::CannotUnderstand:
            return ErrorCode::CorruptData;
        case InstanceFault::Unsupported:
            break;
    }
    return ErrorCode::Unsupported;
}

class InvalidInstance : public Error {
public:
    explicit InvalidInstance(InstanceProblem problem)
        : Error(error_code_of(problem.fault), problem.message()), problem_(std::move(problem)) {}
    const InstanceProblem& problem() const noexcept { return problem_; }

private:
    InstanceProblem problem_;
};

}  // namespace scalestain
