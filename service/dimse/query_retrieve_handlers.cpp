#include "service/dimse/query_retrieve_handlers.hpp"

#include "pipeline/error.hpp"

namespace scalestain {

StoreReply QueryRetrieveHandlers::on_store(const IncomingInstance& instance) {
    throw Error(ErrorCode::Unsupported, "the query/retrieve handlers do not store " + instance.sop_instance_uid);
}

void QueryRetrieveHandlers::on_find(const Query& query, const MatchSink& sink) { queries_.find(query, sink); }

std::vector<std::string> QueryRetrieveHandlers::on_retrieve(const Query& query) {
    return queries_.retrieve_files(query);
}

std::optional<MoveDestination> QueryRetrieveHandlers::resolve_move_destination(const std::string& ae_title) {
    return queries_.move_destination(ae_title);
}

}  // namespace scalestain
