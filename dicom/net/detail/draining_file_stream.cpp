#include "dicom/net/detail/draining_file_stream.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <limits>

namespace scalestain {

DrainingFileConsumer::DrainingFileConsumer(const std::string& path, int earlier_error) : error_(earlier_error) {
    if (error_ != 0) return;
    fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
    if (fd_ < 0) error_ = errno;
}

DrainingFileConsumer::~DrainingFileConsumer() {
    if (fd_ >= 0) ::close(fd_);
}

offile_off_t DrainingFileConsumer::avail() const { return std::numeric_limits<offile_off_t>::max(); }

offile_off_t DrainingFileConsumer::write(const void* buf, offile_off_t buflen) {
    const char* bytes = static_cast<const char*>(buf);
    offile_off_t done = 0;
    while (error_ == 0 && done < buflen) {
        const ssize_t n = ::write(fd_, bytes + done, std::size_t(buflen - done));
        if (n > 0) {
            done += n;
        } else if (n < 0 && errno != EINTR) {
            error_ = errno;
        } else if (n == 0) {
            error_ = EIO;  // write(2) made no progress on a regular file
        }
    }
    return buflen;
}

void DrainingFileConsumer::close() {
    if (fd_ < 0) return;
    if (::close(fd_) != 0 && error_ == 0) error_ = errno;
    fd_ = -1;
}

}  // namespace scalestain
