#include "dicom/net/detail/transcode.hpp"

#include <unistd.h>

#include <atomic>
#include <filesystem>

#include "dicom/core/transfer_syntax.hpp"
#include "dicom/read/instance_transcoder.hpp"

namespace scalestain {

bool sends_unchanged(const std::string& stored, const std::string& target) {
    if (stored == target) return true;
    // DCMTK re-encodes Deflated and Big Endian data sets too; the transcoder only writes the Little Endian ones.
    return transfer_syntax_kind(stored) == PixelEncoding::Native && is_transcode_target(target);
}

OutgoingFile::OutgoingFile(const std::string& path, const std::string& stored, const std::string& target,
                           const std::string& temp_directory)
    : path_(path) {
    if (sends_unchanged(stored, target)) return;
    static std::atomic<std::uint64_t> counter{0};
    const std::filesystem::path folder =
        temp_directory.empty() ? std::filesystem::temp_directory_path() : std::filesystem::path(temp_directory);
    // The process id keeps names unique across daemons sharing a folder; the store's recovery removes
    // whatever a crash left in its temp folder.
    const std::string name = "outgoing-" + std::to_string(::getpid()) + "-" + std::to_string(++counter) + ".part";
    const std::string out = (folder / name).string();
    transcode_instance(path, target, out);  // removes its partial file when it throws
    transcoded_ = out;
}

OutgoingFile::~OutgoingFile() {
    if (transcoded_.empty()) return;
    std::error_code ec;
    std::filesystem::remove(transcoded_, ec);
}

}  // namespace scalestain
