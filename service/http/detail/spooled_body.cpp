#include "service/http/detail/spooled_body.hpp"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <random>
#include <system_error>

#include "pipeline/base/error.hpp"

namespace scalestain {

namespace http = boost::beast::http;

namespace {

// Unique among the processes sharing the folder: the pid, a counter, and a random part against a pid
// reused after a crash left files behind (the store's recovery removes those at the next start).
std::string new_name() {
    static std::atomic<std::uint64_t> counter{0};
    static const std::uint64_t salt = std::random_device{}();
    return "http-body-" + std::to_string(::getpid()) + "-" + std::to_string(salt % 1000000007) + "-" +
           std::to_string(counter.fetch_add(1)) + ".part";
}

}  // namespace

SpooledBody::Parser& SpooledBody::start(http::request_parser<http::string_body>&& header, const std::string& directory,
                                        std::size_t body_limit) {
    discard();
    parser_.emplace(std::move(header));
    parser_->body_limit(body_limit);
    path_ = (std::filesystem::path(directory) / new_name()).string();
    boost::beast::error_code ec;
    // write_new: never an existing file, whatever the name.
    parser_->get().body().open(path_.c_str(), boost::beast::file_mode::write_new, ec);
    if (ec) {
        const std::string failed = path_;
        parser_.reset();
        path_.clear();
        throw Error(ErrorCode::Io, "cannot create " + failed + " for a request body: " + ec.message());
    }
    return *parser_;
}

const std::string& SpooledBody::finish() {
    boost::beast::error_code ignored;
    parser_->get().body().file().close(ignored);
    return path_;
}

void SpooledBody::discard() noexcept {
    if (!parser_) return;
    boost::beast::error_code ignored;
    parser_->get().body().file().close(ignored);
    parser_.reset();
    std::error_code ec;
    std::filesystem::remove(path_, ec);
    path_.clear();
}

}  // namespace scalestain
