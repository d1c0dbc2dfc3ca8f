// C-STORE SCU: sends DICOM files to a peer without transcoding. Used by the outbox forwarder and by
// C-MOVE. The files' own SOP classes and transfer syntaxes are proposed, so what the peer receives is
// the data set exactly as stored here.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace scalestain {

struct StoreScuConfig {
    std::string calling_ae = "SCALESTAIN";
    std::string called_ae;
    std::string host;
    std::uint16_t port = 104;
    std::chrono::seconds connect_timeout{30};  // TCP connect and association negotiation
    std::chrono::seconds dimse_timeout{120};   // waiting for each C-STORE response
};

struct SendResult {
    std::string path;
    bool ok = false;                 // the peer answered success or a warning
    std::uint16_t dimse_status = 0;  // the peer's status; 0 with ok == false when nothing was sent
    std::string message;             // status meaning and the peer's Error Comment, or why it was not sent
};

// Sends `paths` in order, over as few associations as possible (one presentation context per distinct
// (SOP class, transfer syntax) pair, plus Explicit/Implicit VR Little Endian for SOP classes whose files
// are uncompressed, so that such a file can still go out, losslessly converted, to a peer that refuses
// its own syntax). Returns one result per path, in order: a file that cannot be read as DICOM or for
// which the peer accepted no presentation context is reported, not thrown. Throws Error(Io) naming the
// peer when it cannot be reached, rejects the association or the connection fails mid-way;
// Error(InvalidArgument) for an empty host, called AE or an AE title over 16 characters. Thread-safe
// (each call has its own network and association).
std::vector<SendResult> send_files(const StoreScuConfig& config, const std::vector<std::string>& paths);

}  // namespace scalestain
