#include "service/jobs/storage_faults.hpp"

#include <algorithm>
#include <ctime>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

std::string utc_text(WallTime t) {
    const std::time_t seconds = WallClock::to_time_t(t);
    std::tm utc{};
    gmtime_r(&seconds, &utc);
    char buffer[32];
    std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%SZ", &utc);
    return buffer;
}

}  // namespace

bool is_storage_fault(const std::exception& e) noexcept {
    const auto* error = dynamic_cast<const Error*>(&e);
    return error && (error->code() == ErrorCode::Unavailable || error->code() == ErrorCode::ResourceExhausted);
}

std::chrono::seconds StorageFaults::record(const std::string& reason, WallTime now) {
    std::lock_guard lock(mutex_);
    if (!since_) since_ = now;
    reason_ = reason;
    // Doubling stops at max long before the shift could overflow.
    const int doublings = std::min(faults_, 30);
    ++faults_;
    const auto delay = backoff_.initial * (std::int64_t(1) << doublings);
    return std::min<std::chrono::seconds>(delay, std::max(backoff_.max, backoff_.initial));
}

bool StorageFaults::clear() {
    std::lock_guard lock(mutex_);
    const bool was = since_.has_value();
    since_.reset();
    reason_.clear();
    faults_ = 0;
    return was;
}

bool StorageFaults::active() const {
    std::lock_guard lock(mutex_);
    return since_.has_value();
}

std::string StorageFaults::unready_reason() const {
    std::lock_guard lock(mutex_);
    if (!since_) return {};
    return "storage fault: " + reason_ + " since " + utc_text(*since_) + " (met " + std::to_string(faults_) +
           (faults_ == 1 ? " time)" : " times)");
}

}  // namespace scalestain
