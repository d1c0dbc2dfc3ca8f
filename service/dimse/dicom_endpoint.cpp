#include "service/dimse/dicom_endpoint.hpp"

#include <chrono>

#include "dicom/net/dicom_server.hpp"
#include "service/dimse/query_handler.hpp"
#include "service/dimse/query_retrieve_handlers.hpp"
#include "service/dimse/store_handler.hpp"

namespace scalestain {
namespace {

DicomServerConfig server_config(const DicomConfig& c, const std::string& temp_directory) {
    DicomServerConfig s;
    s.ae_title = c.ae_title;
    s.port = static_cast<std::uint16_t>(c.port);
    s.max_associations = c.max_associations;
    s.allowed_calling_aes = c.allowed_calling_aes;
    s.acse_timeout = std::chrono::seconds(c.timeout_seconds);
    s.dimse_timeout = std::chrono::seconds(c.timeout_seconds);
    s.temp_directory = temp_directory;
    return s;
}

}  // namespace

struct DicomEndpoint::Impl {
    Impl(const DicomConfig& config, const std::string& temp_directory, InstanceIntake& intake, DaemonMetrics& metrics,
         InstanceCatalog& catalog, const std::map<std::string, Destination>& destinations)
        : query(catalog, destinations, config.ae_title),
          query_retrieve(query),
          handler(intake, metrics, &query_retrieve),
          server(server_config(config, temp_directory), handler) {}
    QueryHandler query;
    QueryRetrieveHandlers query_retrieve;  // C-FIND, C-MOVE, C-GET
    StoreHandler handler;                  // C-STORE and association events; delegates the rest
    DicomServer server;                    // after the handler: it is stopped and destroyed first
};

DicomEndpoint::DicomEndpoint(const DicomConfig& config, const std::string& temp_directory, InstanceIntake& intake,
                             DaemonMetrics& metrics, InstanceCatalog& catalog,
                             const std::map<std::string, Destination>& destinations)
    : impl_(std::make_unique<Impl>(config, temp_directory, intake, metrics, catalog, destinations)) {}

DicomEndpoint::~DicomEndpoint() { stop(); }

void DicomEndpoint::start() { impl_->server.start(); }
void DicomEndpoint::stop() { impl_->server.stop(); }
std::uint16_t DicomEndpoint::port() const { return impl_->server.bound_port(); }
int DicomEndpoint::active_associations() const { return impl_->server.active_associations(); }

}  // namespace scalestain
