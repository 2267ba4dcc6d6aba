// ebike-link-peer: a simulated motor controller serving a Unix socket, for running the daemon
// with the link backend without hardware (docs/link.md). Prints the peer's state once a
// second until SIGINT/SIGTERM.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "ebike/link/simulated_motor_controller.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: %s SOCKET_PATH [DEADLINE_INTERRUPTS]\n", argv[0]);
    return 2;
  }
  ebike::link::PeerConfig config;
  if (argc == 3)
    config.deadline_interrupts = static_cast<std::uint32_t>(std::strtoul(argv[2], nullptr, 10));
  std::string error;
  auto peer = ebike::link::SimulatedMotorController::serve_unix(argv[1], config, error);
  if (!peer) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  while (!g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::seconds(1));
    const auto s = peer->snapshot();
    std::printf(
        "%s frames=%llu rejected=%llu applied=%.3fNm cmd=%.3fNm%s cuts=%llu resumes=%llu "
        "last_cut_after_frame=%.3fms\n",
        s.connected ? "connected" : "waiting", static_cast<unsigned long long>(s.frames_accepted),
        static_cast<unsigned long long>(s.frames_rejected), s.applied_torque_nm,
        s.commanded_torque_nm, s.torque_zeroed ? " ZEROED" : "",
        static_cast<unsigned long long>(s.deadline_cuts),
        static_cast<unsigned long long>(s.resumes),
        static_cast<double>(s.last_cut_after_frame_ns) * 1e-6);
    std::fflush(stdout);
  }
  return 0;
}
