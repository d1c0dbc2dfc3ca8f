// A DICOM peer the daemon sends derived series to (destinations.NAME), also a C-MOVE destination.
#pragma once

#include <string>
#include <vector>

namespace scalestain {

struct Destination {
    std::string ae_title;
    std::string host;
    int port = 104;
    // Transfer syntax UIDs to propose, most wanted first; empty: each file's own, then the uncompressed
    // ones (dicom/net/transfer_syntax_plan.hpp).
    std::vector<std::string> transfer_syntaxes;

    bool operator==(const Destination&) const = default;
};

}  // namespace scalestain
