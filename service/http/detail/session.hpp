// One HTTP connection of the server (service/http/http_server.hpp), private to service/http: the request loop
// over a plain or TLS stream (TLS detection and handshake, header and body limits, the framing checks of
// detail/request_framing.hpp, spooled bodies, keep-alive, the streamed answers of detail/streamed_response.hpp)
// and the registry through which the server's stop reaches the open connections.
#pragma once

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl/context.hpp>
#include <memory>
#include <mutex>
#include <unordered_map>

#include "service/http/http_server.hpp"

namespace scalestain {

class SessionBase {
public:
    virtual ~SessionBase() = default;
    // Closes the connection once the request being handled, if any, has been answered.
    virtual void shutdown() = 0;
};

// The open sessions, so that stop() can reach idle keep-alive connections.
struct SessionRegistry {
    std::mutex mutex;
    std::unordered_map<SessionBase*, std::weak_ptr<SessionBase>> sessions;
    bool stopping = false;
};

// What every session of one server shares; owned by the server.
struct ServerShared {
    const HttpRouter& router;
    const HttpServerOptions& options;
    SessionRegistry& registry;
    boost::asio::ssl::context* tls = nullptr;  // null: plain HTTP
};

// Serves the connection of `socket` until it ends: HTTPS when shared.tls is set, else plain HTTP. The session
// keeps itself alive (its pending operations hold it) and registers in shared.registry while it lives.
void start_session(boost::asio::ip::tcp::socket&& socket, const ServerShared& shared);

}  // namespace scalestain
