#include "service/http/http_server.hpp"

#include <algorithm>
#include <atomic>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <mutex>
#include <thread>

#include "pipeline/base/error.hpp"
#include "service/common/log.hpp"
#include "service/http/detail/session.hpp"
#include "service/http/detail/tls_context.hpp"

namespace scalestain {

namespace beast = boost::beast;
namespace net = boost::asio;
using tcp = net::ip::tcp;

struct HttpServer::Impl {
    Impl(HttpRouter r, HttpServerOptions o) : router(std::move(r)), options(std::move(o)) {}

    void accept() {
        acceptor.async_accept(net::make_strand(ioc), [this](beast::error_code ec, tcp::socket socket) {
            if (ec == net::error::operation_aborted || !acceptor.is_open()) return;
            if (ec) log_warn("http_accept_failed", {{"error", ec.message()}});
            else start_session(std::move(socket), shared);
            accept();
        });
    }

    HttpRouter router;
    HttpServerOptions options;
    SessionRegistry registry;  // declared before ioc: sessions left in ioc unregister while it is destroyed
    std::unique_ptr<net::ssl::context> tls;  // with options.tls enabled; outlives the sessions (ioc below)
    ServerShared shared{router, options, registry};
    net::io_context ioc;
    tcp::acceptor acceptor{net::make_strand(ioc)};
    std::vector<std::thread> threads;
    std::atomic<unsigned short> port{0};
    std::mutex stop_mutex;
    bool started = false;
    bool stopped = false;
};

HttpServer::HttpServer(HttpRouter router, HttpServerOptions options)
    : impl_(std::make_unique<Impl>(std::move(router), std::move(options))) {}

HttpServer::~HttpServer() { stop(); }

void HttpServer::start() {
    auto& s = *impl_;
    std::lock_guard lock(s.stop_mutex);
    if (s.started) throw Error(ErrorCode::Internal, "HTTP server started twice");
    // Before the port is bound: a certificate that cannot be loaded stops the start with its file named.
    if (s.options.tls.enabled()) {
        s.tls = make_https_context(s.options.tls);
        s.shared.tls = s.tls.get();
    }
    beast::error_code ec;
    const auto address = net::ip::make_address(s.options.bind, ec);
    if (ec) throw Error(ErrorCode::InvalidArgument, "HTTP bind address '" + s.options.bind + "' is no IP address");
    const tcp::endpoint endpoint(address, s.options.port);
    const std::string where = s.options.bind + ":" + std::to_string(s.options.port);
    s.acceptor.open(endpoint.protocol(), ec);
    if (!ec) s.acceptor.set_option(net::socket_base::reuse_address(true), ec);
    if (!ec) s.acceptor.bind(endpoint, ec);
    if (!ec) s.acceptor.listen(net::socket_base::max_listen_connections, ec);
    if (ec) throw Error(ErrorCode::Io, "cannot listen for HTTP on " + where + ": " + ec.message());
    s.port = s.acceptor.local_endpoint().port();
    s.started = true;
    s.accept();
    const int n = std::max(1, s.options.threads);
    for (int i = 0; i < n; ++i) {
        s.threads.emplace_back([&s] {
            while (true) {
                try {
                    s.ioc.run();
                    return;
                } catch (const std::exception& e) {
                    // One failed handler must not take the endpoint down; the loop resumes the others.
                    log_error("http_handler_failed", {{"error", e.what()}});
                }
            }
        });
    }
}

unsigned short HttpServer::port() const noexcept { return impl_->port.load(); }

std::string_view HttpServer::scheme() const noexcept { return impl_->options.tls.enabled() ? "https" : "http"; }

void HttpServer::stop() {
    auto& s = *impl_;
    std::lock_guard lock(s.stop_mutex);
    if (!s.started || s.stopped) return;
    s.stopped = true;
    net::post(s.acceptor.get_executor(), [&s] {
        beast::error_code ignored;
        s.acceptor.close(ignored);
    });
    std::vector<std::shared_ptr<SessionBase>> open;
    {
        std::lock_guard registry_lock(s.registry.mutex);
        s.registry.stopping = true;
        for (auto& [ptr, weak] : s.registry.sessions)
            if (auto session = weak.lock()) open.push_back(std::move(session));
    }
    for (auto& session : open) session->shutdown();
    open.clear();
    for (auto& t : s.threads) t.join();
    s.threads.clear();
}

}  // namespace scalestain
