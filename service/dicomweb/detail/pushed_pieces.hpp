// A body made by a producer that pushes its bytes (the instance transcoder writes to a sink), sent by a
// server that pulls them one piece at a time (HttpResponse::stream): the producer runs on a thread of its
// own, at most kPushedAhead bytes ahead of the reader, so memory holds that much whatever the body's size.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <string_view>

namespace scalestain::dicomweb {

inline constexpr std::size_t kPushedAhead = 1 << 20;

using PushSink = std::function<void(std::string_view bytes)>;

// The pieces `produce` pushes to its sink, each pull returning what was pushed since the last one (waiting
// for the producer when nothing was), "" once it has returned; what it throws is thrown by the pull that
// reaches it. The thread starts at the first pull. Destroyed before the end (the client went away), the
// pieces stop the producer (its sink throws) and wait for its thread.
std::function<std::string()> pushed_pieces(std::function<void(const PushSink&)> produce);

}  // namespace scalestain::dicomweb
