#include "pipeline/base/error.hpp"

#include <cerrno>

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
        case ErrorCode::Unavailable:
            return "unavailable";
        case ErrorCode::Internal:
            return "internal";
    }
    return "internal";
}

ErrorCode errno_code(int err) noexcept {
    switch (err) {
        case ENOSPC:
        case EDQUOT:
        case EFBIG:
            return ErrorCode::ResourceExhausted;
        case EACCES:
        case EPERM:
        case EROFS:
            return ErrorCode::Unavailable;
        case ENOENT:
            return ErrorCode::NotFound;
        default:
            return ErrorCode::Io;
    }
}

}  // namespace scalestain
