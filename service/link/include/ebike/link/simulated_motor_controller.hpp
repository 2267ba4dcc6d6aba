// A simulated motor MCU at the far end of the link (seed 002's slave), for tests and
// development: answers each master frame over a byte stream with sensor data from an
// ebike::sim::Simulator it steps with the torque it applies, and runs the seed's real-time
// check.
//
// Conventions
// - Runs on its own thread (started by the constructor, joined by stop()/the destructor).
//   Like an SPI slave, the reply to master frame k is prepared after frame k-1 and goes out
//   as soon as frame k's bytes are in; then frame k is decoded, applied, the simulator steps
//   one scenario tick (1 ms) and the reply to frame k+1 is prepared. SPI triggers execution:
//   the simulator does not advance while no frames arrive.
// - Motor-interrupt clock: interrupt_rate_hz (15 kHz) counted from the monotonic clock. When
//   more than deadline_interrupts pass after the last valid master frame (15 per 1 kHz tick,
//   30 by default: one tick of margin), the applied torque is zeroed and the status word says
//   so. Not latched: after resume_valid_frames consecutive valid, on-time frames it applies
//   commands again (a master restarted or resumed from SIGSTOP gets its motor back only once
//   it keeps real time). The sequence check restarts after a cut (a new master counts from 1).
// - Applied torque = the command if enable, no master brake flag, no slave brake input, no
//   injected fault and not cut; else 0.
// - snapshot()/errors() from any thread (relaxed atomics). Times: CLOCK_MONOTONIC ns.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "ebike/link/frame.hpp"
#include "ebike/sim/scenario.hpp"

namespace ebike::link {

struct PeerConfig {
  double interrupt_rate_hz = 15'000.0;
  std::uint32_t deadline_interrupts = 30;
  std::uint32_t resume_valid_frames = 5;
  // Default: Ho's 30 N·m / 30 cpm ride (sim::ho_30s_30cpm_scenario), made endless.
  std::optional<sim::Scenario> scenario;
};

struct PeerSnapshot {
  bool connected = false;
  bool awaiting_master = true;  // no valid frame since start
  bool torque_zeroed = false;   // cut by the deadline, not yet resumed
  bool fault = false;
  double applied_torque_nm = 0.0;
  double commanded_torque_nm = 0.0;  // of the last valid frame
  std::uint64_t frames_accepted = 0;
  std::uint64_t frames_rejected = 0;
  std::uint64_t deadline_cuts = 0;
  std::uint64_t resumes = 0;
  std::uint64_t interrupts = 0;  // since start
  std::uint32_t last_interrupts_between_frames = 0;
  std::uint32_t max_interrupts_between_frames = 0;  // between valid frames while not cut
  std::int64_t last_valid_frame_ns = 0;
  std::int64_t last_cut_ns = 0;
  std::int64_t last_cut_after_frame_ns = 0;  // cut time − last valid frame: the cut-off latency
  std::int64_t last_resume_ns = 0;
};

class SimulatedMotorController {
 public:
  // Serves the connected stream `fd` (taken over).
  SimulatedMotorController(int fd, const PeerConfig& config);
  // Listens on a Unix stream socket at `path` (replacing a stale socket file) and serves one
  // master at a time; a master that disconnects may reconnect. nullptr and `error` on failure.
  [[nodiscard]] static std::unique_ptr<SimulatedMotorController> serve_unix(
      const std::string& path, const PeerConfig& config, std::string& error);
  ~SimulatedMotorController();
  SimulatedMotorController(const SimulatedMotorController&) = delete;
  SimulatedMotorController& operator=(const SimulatedMotorController&) = delete;

  void stop() noexcept;
  // A motor-controller fault: zero torque and the fault flag while set.
  void set_fault(bool fault) noexcept { fault_.store(fault, std::memory_order_relaxed); }

  [[nodiscard]] PeerSnapshot snapshot() const noexcept;
  [[nodiscard]] const LinkErrorCounters& errors() const noexcept { return errors_; }
  // Polls snapshot() every 100 µs until `done` holds or timeout_s passes; the final verdict.
  bool wait_until(const std::function<bool(const PeerSnapshot&)>& done, double timeout_s) const;

 private:
  struct Shared;
  SimulatedMotorController(int conn_fd, int listen_fd, std::string listen_path,
                           const PeerConfig& config);
  void run() noexcept;

  PeerConfig config_;
  int conn_fd_ = -1;
  int listen_fd_ = -1;
  std::string listen_path_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> fault_{false};
  LinkErrorCounters errors_{};
  std::unique_ptr<Shared> shared_;
  std::thread thread_;
};

// For process-level tests of a master (a forked loop here, the real daemon later): SIGSTOP
// `master`, wait for the peer to cut the torque, SIGCONT, wait for it to apply commands again.
struct StopProbeResult {
  bool cut = false;
  double cut_after_stop_s = 0.0;        // SIGSTOP sent → peer zeroed torque
  double cut_after_last_frame_s = 0.0;  // last valid frame → cut (what the deadline bounds)
  bool resumed = false;
  double resume_after_cont_s = 0.0;  // SIGCONT sent → peer applying commands again
};
[[nodiscard]] StopProbeResult probe_master_stop(SimulatedMotorController& peer, pid_t master,
                                                double timeout_s);

}  // namespace ebike::link
