// Log lines: logfmt quoting and escaping, JSON escaping and bare numbers, the level filter, whole lines.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "service/common/log.hpp"

using namespace scalestain;

namespace {

constexpr const char* kTs = "2024-05-01T12:00:00.123Z";

TEST(LogFormat, LogfmtLeavesPlainValuesBareAndQuotesTheRest) {
    EXPECT_EQ(format_log_line(LogFormat::Logfmt, kTs, LogLevel::Info, "instance_stored",
                              {{"sop", "1.2.840.1"}, {"bytes", 5120}, {"ok", true}}),
              "ts=2024-05-01T12:00:00.123Z level=info event=instance_stored sop=1.2.840.1 bytes=5120 ok=true");
    EXPECT_EQ(format_log_line(LogFormat::Logfmt, kTs, LogLevel::Warn, "e",
                              {{"a", "two words"},
                               {"b", ""},
                               {"c", "x=y"},
                               {"d", "say \"hi\""},
                               {"e", "line\nbreak\\"},
                               {"f", "back\\slash"}}),
              "ts=2024-05-01T12:00:00.123Z level=warn event=e a=\"two words\" b=\"\" c=\"x=y\" "
              "d=\"say \\\"hi\\\"\" e=\"line\\nbreak\\\\\" f=back\\slash");
}

TEST(LogFormat, LogfmtEscapesControlCharacters) {
    EXPECT_EQ(format_log_line(LogFormat::Logfmt, kTs, LogLevel::Error, "e", {{"v", std::string("a\x01") + "b\tc"}}),
              "ts=2024-05-01T12:00:00.123Z level=error event=e v=\"a\\u0001b\\tc\"");
}

TEST(LogFormat, JsonQuotesStringsAndKeepsNumbersBare) {
    EXPECT_EQ(format_log_line(LogFormat::Json, kTs, LogLevel::Debug, "job_done",
                              {{"id", "7"}, {"seconds", 1.5}, {"n", -3}, {"ok", false}, {"msg", "a\"b\\c\n"}}),
              "{\"ts\":\"2024-05-01T12:00:00.123Z\",\"level\":\"debug\",\"event\":\"job_done\",\"id\":\"7\","
              "\"seconds\":1.5,\"n\":-3,\"ok\":false,\"msg\":\"a\\\"b\\\\c\\n\"}");
    // NaN is no JSON number, so it travels as a string.
    EXPECT_EQ(format_log_line(LogFormat::Json, kTs, LogLevel::Info, "e", {{"x", std::nan("")}}),
              "{\"ts\":\"2024-05-01T12:00:00.123Z\",\"level\":\"info\",\"event\":\"e\",\"x\":\"NaN\"}");
}

TEST(LogLevels, NamesReadBackAndUnknownOnesThrow) {
    for (const auto level : {LogLevel::Debug, LogLevel::Info, LogLevel::Warn, LogLevel::Error})
        EXPECT_EQ(log_level_from_string(to_string(level)), level);
    EXPECT_EQ(log_format_from_string("json"), LogFormat::Json);
    EXPECT_THROW(log_level_from_string("INFO"), std::exception);
    EXPECT_THROW(log_format_from_string("xml"), std::exception);
}

class LogSinkTest : public ::testing::Test {
protected:
    void SetUp() override {
        set_log_sink([this](std::string_view line) {
            std::lock_guard lock(mutex_);
            lines_.emplace_back(line);
        });
    }
    void TearDown() override {
        set_log_sink(nullptr);
        configure_log(LogLevel::Info, LogFormat::Logfmt);
    }
    std::mutex mutex_;
    std::vector<std::string> lines_;
};

TEST_F(LogSinkTest, TheNodeNameEndsEveryLineOnceSet) {
    set_log_node("node-a");
    log_info("first", {{"k", 1}});
    configure_log(LogLevel::Info, LogFormat::Json);
    log_info("second");
    set_log_node("");
    log_info("third");
    std::lock_guard lock(mutex_);
    ASSERT_EQ(lines_.size(), 3u);
    EXPECT_TRUE(lines_[0].ends_with(" event=first k=1 node=node-a")) << lines_[0];
    EXPECT_TRUE(lines_[1].ends_with(",\"event\":\"second\",\"node\":\"node-a\"}")) << lines_[1];
    EXPECT_EQ(lines_[2].find("node"), std::string::npos) << lines_[2];
}

TEST_F(LogSinkTest, LevelFilterDropsLowerLevels) {
    configure_log(LogLevel::Warn, LogFormat::Logfmt);
    log_debug("d");
    log_info("i");
    log_warn("w", {{"k", 1}});
    log_error("e");
    ASSERT_EQ(lines_.size(), 2u);
    EXPECT_NE(lines_[0].find(" level=warn event=w k=1"), std::string::npos) << lines_[0];
    EXPECT_NE(lines_[1].find(" level=error event=e"), std::string::npos) << lines_[1];
    EXPECT_FALSE(log_enabled(LogLevel::Info));
    EXPECT_TRUE(log_enabled(LogLevel::Error));
}

TEST_F(LogSinkTest, TimestampIsUtcWithMilliseconds) {
    log_info("e");
    ASSERT_EQ(lines_.size(), 1u);
    // ts=YYYY-MM-DDTHH:MM:SS.mmmZ
    ASSERT_GE(lines_[0].size(), 27u);
    const std::string ts = lines_[0].substr(3, 24);
    EXPECT_EQ(ts[4], '-');
    EXPECT_EQ(ts[10], 'T');
    EXPECT_EQ(ts[19], '.');
    EXPECT_EQ(ts[23], 'Z');
}

TEST_F(LogSinkTest, ConcurrentEventsGiveWholeLines) {
    configure_log(LogLevel::Info, LogFormat::Json);
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
        threads.emplace_back([t] {
            for (int i = 0; i < 200; ++i) log_info("tick", {{"thread", t}, {"i", i}});
        });
    for (auto& th : threads) th.join();
    ASSERT_EQ(lines_.size(), 800u);
    for (const auto& line : lines_) {
        EXPECT_EQ(line.front(), '{');
        EXPECT_EQ(line.back(), '}');
    }
}

}  // namespace
