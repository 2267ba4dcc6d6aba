// Shared pieces of the link tests: a 1 kHz master loop and socketpair plumbing.
//
// Conventions
// - The loop sleeps to absolute 1 ms deadlines (steady_clock), as the daemon's loop does, so
//   a late tick does not shift the following ones.
// - Exchange durations are recorded per tick for the timing figures the tests print.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <thread>
#include <utility>
#include <vector>

#include <sys/socket.h>

#include "ebike/assistd/backend.hpp"
#include "ebike/link/link_backend.hpp"

namespace ebike::link::test {

inline std::pair<int, int> make_socketpair() {
  int fds[2] = {-1, -1};
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds) != 0) return {-1, -1};
  return {fds[0], fds[1]};
}

struct LoopResult {
  int ticks = 0;
  int valid = 0;
  std::vector<std::int64_t> exchange_ns;  // read() duration per tick
  std::vector<assistd::BackendFrame> frames;
  std::int64_t max_wake_late_ns = 0;  // worst sleep_until overshoot: the machine's scheduling
};

// Runs read/write at 1 kHz for `ticks` ticks (or until `stop` is set), writing `command_nm`
// (or command(tick)).
inline LoopResult run_master(assistd::Backend& backend, int ticks,
                             const std::function<double(int)>& command,
                             const std::atomic<bool>* stop = nullptr) {
  LoopResult r;
  r.exchange_ns.reserve(static_cast<std::size_t>(ticks));
  r.frames.reserve(static_cast<std::size_t>(ticks));
  auto next = std::chrono::steady_clock::now();
  for (int i = 0; i < ticks; ++i) {
    if (stop != nullptr && stop->load()) break;
    std::this_thread::sleep_until(next);
    r.max_wake_late_ns = std::max<std::int64_t>(
        r.max_wake_late_ns, std::chrono::duration_cast<std::chrono::nanoseconds>(
                                std::chrono::steady_clock::now() - next)
                                .count());
    next += std::chrono::milliseconds(1);
    assistd::BackendFrame frame;
    const auto t0 = std::chrono::steady_clock::now();
    backend.read(frame);
    const auto t1 = std::chrono::steady_clock::now();
    backend.write(command(i));
    r.exchange_ns.push_back(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count());
    r.frames.push_back(frame);
    ++r.ticks;
    r.valid += frame.valid ? 1 : 0;
  }
  return r;
}

inline double percentile_us(std::vector<std::int64_t> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1));
  return static_cast<double>(v[i]) * 1e-3;
}

}  // namespace ebike::link::test
