// ebike-link-peer: a simulated motor controller serving a Unix socket, for running the daemon
// with the link backend without hardware (docs/link.md). Prints the peer's state once a
// second until SIGINT/SIGTERM.
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>

#include "ebike/link/simulated_motor_controller.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "ebike-link-peer: a simulated motor controller serving the motor link (docs/link.md) on a "
      "Unix socket, for running assistd's link backend without hardware. Prints its state once "
      "a second until SIGINT or SIGTERM."};
  std::string socket_path;
  ebike::link::PeerConfig config;
  app.add_option("socket", socket_path,
                 "path of the Unix socket to serve (a socket left there is replaced; any other "
                 "file is refused)")
      ->required();
  // The peer's deadline counter runs at its interrupt rate (15 per 1 kHz tick, docs/link.md);
  // 0 would cut at once and more than a second of silence is no deadline.
  app.add_option("deadline_interrupts", config.deadline_interrupts,
                 "interrupts without a valid master frame before the torque is cut")
      ->check(CLI::Range(1U, 1000000U))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::string error;
  auto peer = ebike::link::SimulatedMotorController::serve_unix(socket_path, config, error);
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
