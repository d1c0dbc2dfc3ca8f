// What a scalestain::Error thrown by a callable says: its code and its message. Shared by every test program
// (tests/CMakeLists.txt puts this folder on their include path), so that a test states the expected error in
// one line, e.g. EXPECT_EQ(code_of([&] { parse(text); }), ErrorCode::InvalidArgument).
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "pipeline/base/error.hpp"

namespace scalestain::test {

// The code of the scalestain::Error that fn() throws; fails the test (ADD_FAILURE) when it throws none and
// then returns ErrorCode::Internal.
template <typename Fn>
ErrorCode code_of(Fn&& fn) {
    try {
        fn();
    } catch (const Error& e) {
        return e.code();
    }
    ADD_FAILURE() << "no scalestain::Error thrown";
    return ErrorCode::Internal;
}

// The code and message of the scalestain::Error that fn() throws; fails the test when it throws none.
struct ThrownError {
    ErrorCode code = ErrorCode::Internal;
    std::string message;
};

template <typename Fn>
ThrownError error_of(Fn&& fn) {
    try {
        fn();
    } catch (const Error& e) {
        return {e.code(), e.what()};
    }
    ADD_FAILURE() << "no scalestain::Error thrown";
    return {};
}

// The message of the scalestain::Error that fn() throws; fails the test when it throws none.
template <typename Fn>
std::string message_of(Fn&& fn) {
    return error_of(static_cast<Fn&&>(fn)).message;
}

}  // namespace scalestain::test
