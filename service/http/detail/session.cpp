#include "service/http/detail/session.hpp"

#include <algorithm>
#include <array>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/core/detect_ssl.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <optional>
#include <type_traits>

#include "pipeline/base/error.hpp"
#include "service/common/error_status.hpp"
#include "service/common/header_text.hpp"
#include "service/common/log.hpp"
#include "service/http/detail/request_framing.hpp"
#include "service/http/detail/spooled_body.hpp"
#include "service/http/detail/streamed_response.hpp"
#include "service/http/detail/tls_context.hpp"

namespace scalestain {

namespace beast = boost::beast;
namespace http = boost::beast::http;
namespace net = boost::asio;
using tcp = net::ip::tcp;

namespace {

using PlainStream = beast::tcp_stream;
using TlsStream = beast::ssl_stream<beast::tcp_stream>;

// After the last response over TLS, the close_notify exchange waits this long for the client's.
constexpr std::chrono::seconds kTlsShutdownTimeout{2};
// After the answer to plain HTTP on the HTTPS port, what the client still sends is drained this long before
// the close, so that the client reads the answer instead of a connection reset.
constexpr std::chrono::seconds kLingerTimeout{1};

HttpResponse error_response(int status, std::string_view code, const std::string& message) {
    return HttpResponse::json(status, http_error_body(code, message));
}

// One connection, plain or TLS: the same request loop, limits and routes over either stream. With TLS the
// connection first proves to be a TLS ClientHello and completes its handshake within the handshake timeout;
// everything runs on the connection's strand, so a slow or silent client holds up no other one.
template <class Stream>
class Session final : public SessionBase, public std::enable_shared_from_this<Session<Stream>> {
    static constexpr bool kTls = std::is_same_v<Stream, TlsStream>;

public:
    Session(tcp::socket&& socket, const ServerShared& shared)
        : stream_(make_stream(std::move(socket), shared.tls)), shared_(shared), options_(shared.options) {}

    ~Session() override {
        std::lock_guard lock(shared_.registry.mutex);
        shared_.registry.sessions.erase(this);
    }

    void run() {
        {
            std::lock_guard lock(shared_.registry.mutex);
            if (shared_.registry.stopping) stopping_ = true;
            shared_.registry.sessions.emplace(this, this->weak_from_this());
        }
        beast::error_code ignored;
        const auto peer = lowest().socket().remote_endpoint(ignored);
        if (!ignored) client_ = peer.address().to_string();
        net::dispatch(stream_.get_executor(), [self = this->shared_from_this()] {
            if constexpr (kTls) self->detect();
            else self->read();
        });
    }

    void shutdown() override {
        net::post(stream_.get_executor(), [self = this->shared_from_this()] {
            self->stopping_ = true;
            if (!self->busy_) self->close();
        });
    }

private:
    static Stream make_stream(tcp::socket&& socket, net::ssl::context* tls) {
        if constexpr (kTls) return Stream(std::move(socket), *tls);
        else return Stream(std::move(socket));
    }

    beast::tcp_stream& lowest() { return beast::get_lowest_layer(stream_); }

    // ---- TLS only: detection and handshake

    // The first bytes tell a TLS ClientHello from plain HTTP; the handshake then starts from them. One
    // deadline covers both.
    void detect() {
        if (stopping_) return close();
        lowest().expires_after(options_.handshake_timeout);
        beast::async_detect_ssl(lowest(), buffer_,
                                beast::bind_front_handler(&Session::on_detect, this->shared_from_this()));
    }

    void on_detect(beast::error_code ec, bool tls) {
        if (ec == beast::error::timeout)
            return refuse_tls("handshake_timeout", "no TLS ClientHello within the handshake timeout");
        if (ec) return close();  // closed (or stopped) before a byte came: a port probe, not a client
        if (!tls) return answer_plain_http();
        if constexpr (kTls)
            stream_.async_handshake(net::ssl::stream_base::server, buffer_.data(),
                                    beast::bind_front_handler(&Session::on_handshake, this->shared_from_this()));
    }

    void on_handshake(beast::error_code ec, std::size_t used) {
        if constexpr (kTls) {
            if (ec == net::error::operation_aborted && stopping_) return close();
            if (ec) return refuse_tls(handshake_failure_reason(ec, stream_.native_handle()), ec.message());
            buffer_.consume(used);
            handshaken_ = true;
            client_certificate_ = verified_client_subject(stream_.native_handle());
            read();
        }
    }

    void refuse_tls(std::string_view reason, const std::string& message) {
        if (options_.tls_failures) options_.tls_failures->with({std::string(reason)}).inc();
        log_warn("http_tls_failed", {{"reason", reason}, {"client", client_}, {"error", message}});
        close();
    }

    // Plain HTTP on the HTTPS port: a 400 in clear that says so (no route runs), then the connection ends.
    void answer_plain_http() {
        if (options_.tls_failures) options_.tls_failures->with({"plain_http"}).inc();
        log_warn("http_tls_failed",
                 {{"reason", "plain_http"}, {"client", client_}, {"error", "plain HTTP sent to the HTTPS port"}});
        busy_ = true;
        prepare(error_response(400, "https_required", "this port speaks HTTPS only: use https://"), false, false);
        write_in_clear_and_linger();
    }

    // Sends res_ over the TCP stream itself, then ends the connection: the send side is shut at once and what
    // the client still sends is drained for kLingerTimeout, so that the client reads the answer instead of a
    // reset (a close with unread bytes resets the connection).
    void write_in_clear_and_linger() {
        lowest().expires_after(options_.timeout);
        http::async_write(lowest(), res_, [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
            if (ec) return self->close();
            beast::error_code ignored;
            self->lowest().socket().shutdown(tcp::socket::shutdown_send, ignored);
            self->lowest().expires_after(kLingerTimeout);
            self->drain();
        });
    }

    void drain() {
        lowest().async_read_some(net::buffer(scratch_),
                                 [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
                                     if (ec) return self->close();
                                     self->drain();
                                 });
    }

    // ---- both: the request loop

    void read() {
        busy_ = false;
        if (stopping_) return close(true);
        parser_.emplace();
        parser_->header_limit(static_cast<std::uint32_t>(std::min<std::size_t>(options_.max_header_bytes, UINT32_MAX)));
        body_limit_ = options_.max_body_bytes;
        // With per-route limits the header is read under the largest of them (Beast checks a Content-Length
        // against the limit as soon as the header is in); on_header then applies the route's own.
        std::size_t header_limit = body_limit_;
        for (const HttpBodyLimit& limit : options_.body_limits) header_limit = std::max(header_limit, limit.max_bytes);
        parser_->body_limit(header_limit);
        lowest().expires_after(options_.timeout);
        // The header alone first, whatever the route: its framing is checked before a byte of the body is read.
        http::async_read_header(stream_, buffer_, *parser_,
                                beast::bind_front_handler(&Session::on_header, this->shared_from_this()));
    }

    // The header is in: a request framed ambiguously is refused here, and the body limit of the request's
    // route applies to the rest.
    void on_header(beast::error_code ec, std::size_t bytes) {
        // A Content-Length above every limit fails the header read itself (the header is complete then): the
        // 413 names the route's limit, from the header parsed so far.
        if (ec && ec != http::error::body_limit) return on_read(ec, bytes);
        if (auto refusal = framing_refusal(parser_->get().base())) return refuse(std::move(*refusal));
        const auto& req = parser_->get();
        const std::string_view target(req.target().data(), req.target().size());
        const std::string_view method(req.method_string().data(), req.method_string().size());
        const HttpBodyLimit* route_limit = nullptr;
        for (const HttpBodyLimit& limit : options_.body_limits) {
            if (limit.method == method && target.substr(0, limit.path_prefix.size()) == limit.path_prefix) {
                body_limit_ = limit.max_bytes;
                route_limit = &limit;
                break;
            }
        }
        if (ec) return on_read(ec, bytes);
        parser_->body_limit(body_limit_);
        if (const auto length = parser_->content_length(); length && *length > body_limit_)
            return on_read(http::error::body_limit, bytes);
        // No body (Content-Length: 0, or neither length field): the request is complete with its header, and
        // a read now would wait for a next request instead of answering this one.
        if (parser_->is_done()) return on_read({}, bytes);
        lowest().expires_after(options_.timeout);
        if (route_limit && !route_limit->spool_directory.empty()) {
            try {
                spool_.start(std::move(*parser_), route_limit->spool_directory, body_limit_);
                return read_spooled_body();
            } catch (const Error& e) {
                // The file's path is for the log, not for the client.
                log_error("http_spool_failed", {{"client", client_}, {"error", e.what()}});
                busy_ = true;
                return reply(error_response(http_status(e.code()), to_string(e.code()),
                                            "cannot create a file for a request body (the daemon's log says why)"),
                             false);
            }
        }
        http::async_read(stream_, buffer_, *parser_,
                         beast::bind_front_handler(&Session::on_read, this->shared_from_this()));
    }

    // A spooled body is read piece by piece, the timeout applying to each: a large upload is cut when it
    // stalls, not because it takes longer than one timeout in all.
    void read_spooled_body() {
        lowest().expires_after(options_.timeout);
        http::async_read_some(stream_, buffer_, spool_.parser(),
                              beast::bind_front_handler(&Session::on_spooled_piece, this->shared_from_this()));
    }

    void on_spooled_piece(beast::error_code ec, std::size_t bytes) {
        if (!ec && !spool_.parser().is_done()) return read_spooled_body();
        on_read(ec, bytes);
    }

    void on_read(beast::error_code ec, std::size_t) {
        const bool spooled = spool_.active();
        if (ec) spool_.discard();  // a body cut short or refused leaves no file
        if (ec == http::error::end_of_stream || ec == net::error::eof) return close(true);
        if (ec == net::error::operation_aborted || ec == beast::error::timeout ||
            ec == net::ssl::error::stream_truncated)
            return close();
        busy_ = true;
        if (ec == http::error::body_limit)
            return reply(error_response(413, "payload_too_large",
                                        "request body exceeds " + std::to_string(body_limit_) + " bytes"),
                         false);
        if (ec == http::error::header_limit)
            return reply(
                error_response(431, "header_too_large",
                               "request header exceeds " + std::to_string(options_.max_header_bytes) + " bytes"),
                false);
        // A full storage file system stops a spooled body with an answer, not a reset.
        if (spooled && (ec == boost::system::errc::no_space_on_device || ec == boost::system::errc::file_too_large))
            return reply(
                error_response(http_status(ErrorCode::ResourceExhausted), to_string(ErrorCode::ResourceExhausted),
                               "the request body does not fit in the spool folder: " + ec.message()),
                false);
        if (ec) {
            // Malformed HTTP gets an answer (Beast's parser refuses, among others, a Content-Length after
            // Transfer-Encoding: chunked and either one twice); a connection broken or ended mid-request does not.
            if (ec != http::error::partial_message &&
                ec.category() == http::make_error_code(http::error::bad_target).category())
                return refuse(
                    FramingRefusal{400, "bad_request", "malformed", "malformed HTTP request: " + ec.message()});
            return close();
        }
        // The header of whichever parser read the request: the in-memory one or the spooling one.
        http::basic_parser<true>& parser = spool_.active() ? static_cast<http::basic_parser<true>&>(spool_.parser())
                                                           : static_cast<http::basic_parser<true>&>(*parser_);
        const http::request_header<>& req = spool_.active() ? spool_.parser().get().base() : parser_->get().base();
        HttpRequest request;
        request.method = std::string(req.method_string());
        request.target = std::string(req.target());
        const auto q = request.target.find('?');
        request.path = request.target.substr(0, q);
        if (q != std::string::npos) request.query = request.target.substr(q + 1);
        for (const auto& field : req) {
            const auto name = field.name_string();
            auto& value = request.headers[ascii_lower(std::string_view(name.data(), name.size()))];
            value += (value.empty() ? "" : ", ") + std::string(field.value());
        }
        if (spool_.active()) request.body_file = spool_.finish();
        else request.body = std::move(parser_->get().body());
        request.client = client_;
        request.scheme = kTls ? "https" : "http";
        request.client_certificate = client_certificate_;
        const bool head = req.method() == http::verb::head;
        const bool keep_alive = parser.keep_alive();
        request_version_ = req.version();
        HttpResponse response = shared_.router.dispatch(std::move(request));
        spool_.discard();
        reply(std::move(response), keep_alive, head);
    }

    // A request refused before routing: counted, logged, answered, and the connection ended without reading
    // further, so that nothing after the refused header is taken for a request.
    void refuse(FramingRefusal refusal) {
        busy_ = true;
        if (options_.refused_requests) options_.refused_requests->with({std::string(refusal.reason)}).inc();
        log_warn(
            "http_request_refused",
            {{"reason", refusal.reason}, {"client", client_}, {"status", refusal.status}, {"error", refusal.message}});
        auto response = error_response(refusal.status, refusal.code, refusal.message);
        if constexpr (kTls) {
            // Through the TLS stream, then the usual close_notify exchange.
            reply(std::move(response), false);
        } else {
            prepare(std::move(response), false, false);
            write_in_clear_and_linger();
        }
    }

    void prepare(HttpResponse response, bool keep_alive, bool head) {
        res_ = {};
        res_.version(11);
        res_.result(static_cast<unsigned>(response.status));
        res_.set(http::field::server, "scalestaind/" SCALESTAIN_VERSION);
        res_.set("X-Content-Type-Options", "nosniff");  // no response is sniffed into another type (a script)
        res_.set(http::field::content_type, response.content_type);
        for (const auto& [name, value] : response.headers) res_.set(name, value);
        res_.keep_alive(keep_alive && !stopping_ && !server_stopping());
        const auto length = response.body.size();
        if (!head) res_.body() = std::move(response.body);
        res_.content_length(length);
    }

    void reply(HttpResponse response, bool keep_alive, bool head = false) {
        std::function<std::string()> streamed = std::move(response.stream);
        prepare(std::move(response), keep_alive, head);
        lowest().expires_after(options_.timeout);
        if (streamed) return write_streamed(std::move(streamed), head);
        http::async_write(stream_, res_, beast::bind_front_handler(&Session::on_write, this->shared_from_this()));
    }

    // A body made while it is sent: the prepared header, then the pieces as chunks (detail/
    // streamed_response.hpp). Its length is unknown, so a HEAD gets the header without one, and nothing
    // is produced for it. HTTP/1.0 has no chunked coding: such a client gets the pieces as they are and the
    // end of the body is the end of the connection.
    void write_streamed(std::function<std::string()> producer, bool head) {
        res_.erase(http::field::content_length);
        const bool chunked = request_version_ >= 11;
        if (!chunked) res_.keep_alive(false);
        if (head)
            return http::async_write(stream_, res_,
                                     beast::bind_front_handler(&Session::on_write, this->shared_from_this()));
        StreamedResponse<Stream>::start(
            stream_, lowest(), options_.timeout, res_.base(), chunked, std::move(producer),
            [self = this->shared_from_this()] { return self->stopping_; },
            [self = this->shared_from_this()](beast::error_code ec) { self->on_write(ec, 0); });
    }

    // Tells the client not to reuse a connection that a stop in progress is about to close.
    bool server_stopping() const {
        std::lock_guard lock(shared_.registry.mutex);
        return shared_.registry.stopping;
    }

    void on_write(beast::error_code ec, std::size_t) {
        if (ec) return close();
        if (!res_.keep_alive() || stopping_) return close(true);
        read();
    }

    // Ends the connection. `graceful` (nothing in flight, the last answer sent): over TLS a close_notify
    // exchange first, bounded by kTlsShutdownTimeout, so the client sees an end, not a truncation.
    void close(bool graceful = false) {
        if constexpr (kTls) {
            if (graceful && handshaken_ && !closing_) {
                closing_ = true;
                lowest().expires_after(kTlsShutdownTimeout);
                return stream_.async_shutdown(
                    [self = this->shared_from_this()](beast::error_code) { self->close_socket(); });
            }
        }
        close_socket();
    }

    void close_socket() {
        beast::error_code ignored;
        lowest().socket().shutdown(tcp::socket::shutdown_send, ignored);
        lowest().socket().close(ignored);
    }

    Stream stream_;
    beast::flat_buffer buffer_;
    std::optional<http::request_parser<http::string_body>> parser_;
    SpooledBody spool_;                      // the body of a request whose route streams it to a file
    http::response<http::string_body> res_;  // alive until its async_write completes
    const ServerShared& shared_;
    const HttpServerOptions& options_;
    std::string client_;              // the peer's address
    std::string client_certificate_;  // the verified client certificate's subject (TLS)
    std::array<char, 4096> scratch_{};
    // Touched only on the session's strand.
    bool stopping_ = false;
    bool busy_ = false;
    bool handshaken_ = false;
    bool closing_ = false;
    std::size_t body_limit_ = 0;     // of the request being read
    unsigned request_version_ = 11;  // of the request being answered: 10 for HTTP/1.0
};

}  // namespace

void start_session(tcp::socket&& socket, const ServerShared& shared) {
    if (shared.tls) std::make_shared<Session<TlsStream>>(std::move(socket), shared)->run();
    else std::make_shared<Session<PlainStream>>(std::move(socket), shared)->run();
}

}  // namespace scalestain
