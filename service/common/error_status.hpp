// The one place where an ErrorCode becomes an outside-world status: a process exit code today, DIMSE and
// HTTP statuses as the daemon grows. Boundaries call these; nothing else invents statuses.
#pragma once

#include "pipeline/base/error.hpp"

namespace scalestain {

// sysexits(3)-style exit codes: 64 usage, 65 bad input data (also a conflict with stored data), 66 missing input, 69
// unsupported, 70 internal, 73/74 output and I/O trouble, 75 temporary failure (Unavailable: try again later).
int exit_code(ErrorCode code) noexcept;

// HTTP status of a request that failed with `code`: 400 InvalidArgument, 404 NotFound, 409 Conflict, 422
// Unsupported (well-formed but not handled), 503 ResourceExhausted and Unavailable (retry later), 500 for the rest.
int http_status(ErrorCode code) noexcept;

// What an HTTP request is refused for before anything fails, which no ErrorCode names: content
// negotiation. NotAcceptable 406 (no representation the Accept header allows can be made),
// UnsupportedMediaType 415 (a request body of a media type not taken).
enum class HttpRefusal { NotAcceptable, UnsupportedMediaType };
int http_status(HttpRefusal refusal) noexcept;

// The other way, for a client of the daemon's HTTP (the CLI's job commands): the code whose exit status
// tells what a failed answer meant. 401 and 403 are InvalidArgument (the credential given is wrong), 503
// Unavailable (try again later), any other 5xx Internal.
ErrorCode error_code_of_http_status(int status) noexcept;

}  // namespace scalestain
