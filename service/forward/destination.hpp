// A DICOM peer the daemon sends derived series to (destinations.NAME), also a C-MOVE destination.
#pragma once

#include <string>

namespace scalestain {

struct Destination {
    std::string ae_title;
    std::string host;
    int port = 104;

    bool operator==(const Destination&) const = default;
};

}  // namespace scalestain
