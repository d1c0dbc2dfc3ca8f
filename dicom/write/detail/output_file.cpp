#include "dicom/write/detail/output_file.hpp"

#include <cerrno>
#include <cstring>

#include "pipeline/base/error.hpp"

namespace scalestain {

File open_file(const std::string& path, const char* mode) {
    File file(std::fopen(path.c_str(), mode));
    if (!file) throw Error(errno_code(errno), "cannot open " + path + ": " + std::strerror(errno));
    return file;
}

void write_bytes(std::FILE* file, const void* data, std::size_t size, const std::string& path) {
    if (size != 0 && std::fwrite(data, 1, size, file) != size) {
        const int err = errno;
        throw Error(errno_code(err), "cannot write " + path + ": " + std::strerror(err));
    }
}

void seek_to(std::FILE* file, long long offset, const std::string& path) {
    if (fseeko(file, off_t(offset), SEEK_SET) != 0)
        throw Error(ErrorCode::Io, "cannot seek in " + path + ": " + std::strerror(errno));
}

long long seek_to_end(std::FILE* file, const std::string& path) {
    const off_t end = fseeko(file, 0, SEEK_END) == 0 ? ftello(file) : off_t(-1);
    if (end < 0) throw Error(ErrorCode::Io, "cannot seek in " + path + ": " + std::strerror(errno));
    return (long long)(end);
}

void close_file(File& file, const std::string& path) {
    if (!file) return;
    if (std::fclose(file.release()) != 0)
        throw Error(errno_code(errno), "cannot close " + path + ": " + std::strerror(errno));
}

}  // namespace scalestain
