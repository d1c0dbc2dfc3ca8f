// The daemon's answers to DICOM traffic, as the services of a DicomServer (dicom/net/dicom_server.hpp):
// C-STORE into the intake (IntakeStoreHandler), C-FIND / C-MOVE / C-GET from the catalog (QueryHandler),
// association events to the log and metrics (AssociationLog). The daemon owns these and the server.
#pragma once

#include <map>
#include <string>

#include "dicom/net/dicom_server.hpp"
#include "service/dimse/association_log.hpp"
#include "service/dimse/dicom_config.hpp"
#include "service/dimse/query_handler.hpp"
#include "service/dimse/store_handler.hpp"
#include "service/forward/destination.hpp"

namespace scalestain {

// The server configuration for the daemon's [dicom] settings, receiving into `temp_directory` (the store's
// tmp folder, so that instances can be renamed into place). Pure.
DicomServerConfig dicom_server_config(const DicomConfig& config, const std::string& temp_directory);

class DimseServices {
public:
    // Instances go to `intake`; queries and retrieves are answered from `catalog` with `ae_title` as
    // Retrieve AE Title; moves go to `destinations` (by AE title). References must outlive this.
    DimseServices(InstanceIntake& intake, DaemonMetrics& metrics, InstanceCatalog& catalog,
                  const std::map<std::string, Destination>& destinations, const std::string& ae_title);
    DimseServices(const DimseServices&) = delete;
    DimseServices& operator=(const DimseServices&) = delete;

    // Every service, for DicomServer; valid as long as this object.
    DicomServices services();

private:
    IntakeStoreHandler store_;
    QueryHandler queries_;
    AssociationLog log_;
};

}  // namespace scalestain
