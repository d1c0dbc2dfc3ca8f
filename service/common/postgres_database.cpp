#include "pipeline/base/error.hpp"
#include "service/common/detail/database_backend.hpp"

namespace scalestain::detail {

std::unique_ptr<Connection> connect_postgres(const std::string& url, const std::string&) {
    throw Error(ErrorCode::Unsupported, "postgresql: not built in, cannot connect to " + url);
}

}  // namespace scalestain::detail
