#include "pipeline/error.hpp"

namespace scalestain {

std::string_view to_string(ErrorCode code) noexcept {
    switch (code) {
        case ErrorCode::InvalidArgument:
            return "invalid_argument";
        case ErrorCode::CorruptData:
            return "corrupt_data";
        case ErrorCode::Unsupported:
            return "unsupported";
        case ErrorCode::NotFound:
            return "not_found";
        case ErrorCode::Conflict:
            return "conflict";
        case ErrorCode::Io:
            return "io";
        case ErrorCode::ResourceExhausted:
            return "resource_exhausted";
        case ErrorCode::Internal:
            return "internal";
    }
    return "internal";
}

}  // namespace scalestain
