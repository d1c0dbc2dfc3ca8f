// Collects the daemon's log lines (service/common/log.hpp) while alive, for tests that check what was logged.
#pragma once

#include <algorithm>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "service/common/log.hpp"

namespace scalestain::test {

class LogCapture {
public:
    LogCapture() {
        set_log_sink([this](std::string_view line) {
            std::lock_guard lock(mutex_);
            lines_.emplace_back(line);
        });
    }
    ~LogCapture() { set_log_sink(nullptr); }
    LogCapture(const LogCapture&) = delete;
    LogCapture& operator=(const LogCapture&) = delete;

    // The lines that contain `text`.
    std::vector<std::string> with(const std::string& text) const {
        std::lock_guard lock(mutex_);
        std::vector<std::string> out;
        for (const std::string& l : lines_)
            if (l.find(text) != std::string::npos) out.push_back(l);
        return out;
    }

    // Whether one line contains every one of `parts`.
    bool has(const std::vector<std::string>& parts) const {
        std::lock_guard lock(mutex_);
        return std::any_of(lines_.begin(), lines_.end(), [&](const std::string& line) {
            return std::all_of(parts.begin(), parts.end(),
                               [&](const std::string& p) { return line.find(p) != std::string::npos; });
        });
    }

private:
    mutable std::mutex mutex_;
    std::vector<std::string> lines_;
};

}  // namespace scalestain::test
