#include "service/common/error_status.hpp"

namespace scalestain {

int exit_code(ErrorCode code) noexcept {
    switch (code) {
        case ErrorCode::InvalidArgument:
            return 64;
        case ErrorCode::CorruptData:
        case ErrorCode::Conflict:
            return 65;
        case ErrorCode::NotFound:
            return 66;
        case ErrorCode::Unsupported:
            return 69;
        case ErrorCode::Internal:
            return 70;
        case ErrorCode::ResourceExhausted:
            return 73;
        case ErrorCode::Io:
            return 74;
        case ErrorCode::Unavailable:
            return 75;
    }
    return 70;
}

int http_status(ErrorCode code) noexcept {
    switch (code) {
        case ErrorCode::InvalidArgument:
            return 400;
        case ErrorCode::NotFound:
            return 404;
        case ErrorCode::Conflict:
            return 409;
        case ErrorCode::Unsupported:
            return 422;
        case ErrorCode::ResourceExhausted:
        case ErrorCode::Unavailable:
            return 503;
        case ErrorCode::CorruptData:
        case ErrorCode::Io:
        case ErrorCode::Internal:
            return 500;
    }
    return 500;
}

int http_status(HttpRefusal refusal) noexcept {
    switch (refusal) {
        case HttpRefusal::NotAcceptable:
            return 406;
        case HttpRefusal::UnsupportedMediaType:
            return 415;
    }
    return 400;
}

ErrorCode error_code_of_http_status(int status) noexcept {
    switch (status) {
        case 400:
        case 401:
        case 403:
        case 413:
            return ErrorCode::InvalidArgument;
        case 404:
            return ErrorCode::NotFound;
        case 409:
            return ErrorCode::Conflict;
        case 422:
            return ErrorCode::Unsupported;
        case 503:
            return ErrorCode::Unavailable;
        default:
            return status >= 500 ? ErrorCode::Internal : ErrorCode::InvalidArgument;
    }
}

}  // namespace scalestain
