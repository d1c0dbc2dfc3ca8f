// The Q/R side of the DICOM server as DicomHandlers: C-FIND, C-MOVE and C-GET answered by a QueryHandler.
// Meant to be passed as the `queries` of StoreHandler / DicomEndpoint, which keep C-STORE for themselves.
#pragma once

#include "dicom/net/dicom_server.hpp"
#include "service/dimse/query_handler.hpp"

namespace scalestain {

class QueryRetrieveHandlers final : public DicomHandlers {
public:
    // Keeps a reference to `queries`, which must outlive this. Every method is thread-safe.
    explicit QueryRetrieveHandlers(QueryHandler& queries) : queries_(queries) {}

    // Not a storage handler: throws Error(Unsupported) (answered 0x0122).
    StoreReply on_store(const IncomingInstance& instance) override;

    bool supports_find() const override { return true; }
    // QueryHandler::find; its Error is answered through query_failure_status().
    void on_find(const Query& query, const MatchSink& sink) override;
    bool supports_retrieve() const override { return true; }
    // QueryHandler::retrieve_files.
    std::vector<std::string> on_retrieve(const Query& query) override;
    // QueryHandler::move_destination.
    std::optional<MoveDestination> resolve_move_destination(const std::string& ae_title) override;

private:
    QueryHandler& queries_;
};

}  // namespace scalestain
