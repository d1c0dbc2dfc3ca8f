// The project's one error type. Thrown inside a module, caught only at boundaries (a CLI command, a DCMTK
// callback, an HTTP handler, a worker marking its job failed), where its code is mapped once to an exit
// status, a DIMSE status or an HTTP status.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace scalestain {

enum class ErrorCode {
    InvalidArgument,    // the caller asked for something that makes no sense (bad option, size, name)
    CorruptData,        // input bytes that cannot be decoded (broken JPEG, truncated PNG, bad DICOM)
    Unsupported,        // well-formed input we do not handle (a grayscale slide, an unknown codec)
    NotFound,           // a named thing does not exist (stain preset, file, job)
    Conflict,           // the target's current state does not allow the request: other content under an
                        // identity already taken (a stored SOP Instance UID), a retry of a job that has not failed
    Io,                 // reading or writing outside the process failed
    ResourceExhausted,  // disk full, memory or queue limits reached
    Unavailable,        // the environment refuses for now (storage read-only or not permitted, database busy or
                        // failing): not the request's fault, the same request may succeed later
    Internal,           // a broken invariant: a bug
};

// Short stable name of a code, for logs and JSON ("invalid_argument", "corrupt_data", ...).
std::string_view to_string(ErrorCode code) noexcept;

// The code of a failed system call's errno, so that every file write classifies it alike: ResourceExhausted
// for a full disk or quota, or a file beyond the file size limit (ENOSPC, EDQUOT, EFBIG); Unavailable for a
// storage that refuses writes (EACCES, EPERM, EROFS); NotFound for ENOENT; Io otherwise.
ErrorCode errno_code(int err) noexcept;

class Error : public std::runtime_error {
public:
    Error(ErrorCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
    ErrorCode code() const noexcept { return code_; }

private:
    ErrorCode code_;
};

}  // namespace scalestain
