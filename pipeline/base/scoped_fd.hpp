// A file descriptor closed when it goes out of scope; errors on close after a successful fsync carry no new
// information, and a read-only descriptor has none to report.
#pragma once

#include <unistd.h>

namespace scalestain {

struct ScopedFd {
    int fd = -1;
    ~ScopedFd() {
        if (fd >= 0) ::close(fd);
    }
};

}  // namespace scalestain
