// Private to dicom/net: a stored file as it goes out in the transfer syntax a peer accepted, for the store
// SCU (forwarding, C-MOVE) and C-GET sub-operations alike.
#pragma once

#include <string>

namespace scalestain {

// Whether DCMTK sends a file stored in `stored` in `target` without touching its pixel data: the same
// syntax, or one uncompressed syntax to another (DCMTK re-encodes the data set, the values stay).
bool sends_unchanged(const std::string& stored, const std::string& target);

// The file at `path` (stored in `stored`) to send in `target`: the file itself when sends_unchanged, else a
// temporary copy in `temp_directory` written by transcode_instance (dicom/read/instance_transcoder.hpp:
// frame by frame, never the whole decoded instance in memory), removed when this object goes. DCMTK then
// streams it from disk (DIMSE_storeUser with a file name loads large values through its write cache).
// Throws what transcode_instance throws: Error(Unsupported) when `target` is no transcode target or the
// pixel data cannot be decoded, Error(CorruptData) / Error(Io) when it cannot be read or written.
class OutgoingFile {
public:
    OutgoingFile(const std::string& path, const std::string& stored, const std::string& target,
                 const std::string& temp_directory);
    ~OutgoingFile();
    OutgoingFile(const OutgoingFile&) = delete;
    OutgoingFile& operator=(const OutgoingFile&) = delete;

    const std::string& path() const noexcept { return transcoded_.empty() ? path_ : transcoded_; }
    bool transcoded() const noexcept { return !transcoded_.empty(); }

private:
    std::string path_;
    std::string transcoded_;  // the temporary file; empty when the stored file goes out
};

}  // namespace scalestain
