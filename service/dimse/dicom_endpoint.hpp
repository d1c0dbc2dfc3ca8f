// The daemon's DICOM port: a DicomServer answering C-STORE with a StoreHandler and C-FIND / C-MOVE /
// C-GET with a QueryHandler over the catalog, configured from DicomConfig.
// Kept behind this small interface so that code owning the InstanceStore does not depend on the network
// types.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "service/dimse/dicom_config.hpp"
#include "service/forward/destination.hpp"

namespace scalestain {

class InstanceCatalog;
class InstanceIntake;
struct DaemonMetrics;

class DicomEndpoint {
public:
    // Instances are received into `temp_directory` (the store's tmp folder, so that they can be renamed
    // into place) and handed to `intake`. Queries and retrieves are answered from `catalog`, moves go to
    // `destinations` (by AE title). References must outlive this. Throws Error(InvalidArgument) for a bad
    // AE title, association limit or temp folder.
    DicomEndpoint(const DicomConfig& config, const std::string& temp_directory, InstanceIntake& intake,
                  DaemonMetrics& metrics, InstanceCatalog& catalog,
                  const std::map<std::string, Destination>& destinations);
    ~DicomEndpoint();  // stop()
    DicomEndpoint(const DicomEndpoint&) = delete;
    DicomEndpoint& operator=(const DicomEndpoint&) = delete;

    // Opens the port and serves on background threads. Throws Error(Io) when the port cannot be opened.
    void start();
    // Stops accepting, lets running associations finish (up to the server's grace period), aborts the
    // rest. Idempotent.
    void stop();
    // The listening port (the ephemeral one for port 0); 0 before start(). Thread-safe.
    std::uint16_t port() const;
    // Associations being served. Thread-safe.
    int active_associations() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace scalestain
