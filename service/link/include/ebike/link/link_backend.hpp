// The motor-controller link of seed 002 as a daemon backend: one frame exchange per control
// tick with the motor MCU, over spidev on the Pi or a byte stream in development.
//
// Conventions
// - One exchange per tick, in read(): it sends the command stored by the previous tick's
//   write() and receives the slave's reply. The exchange sits at the top of the tick, right
//   after the loop wakes, so the slave's deadline watches the wake-up jitter only, not the
//   computation's. write() only stores (clamped to the int16 Q range, ±128 N·m; NaN → 0).
//   Latency: the reply to exchange k holds what the slave sampled after taking frame k-1
//   (an SPI slave prepares its reply before it reads the new frame): data ≤ 1 tick old, and a
//   command reaches the motor one tick after write(). docs/link.md.
// - read()/write(): control thread, no allocation, no unbounded wait (stream: ppoll bounded by
//   reply_timeout_fraction × period_s; spidev: one ioctl of a fixed length). valid=false on
//   any error, each counted by kind. status()/description: management thread; counters and
//   the peer's state are relaxed atomics.
// - The master flags: enable after the first write() (before it the slave applies nothing),
//   brake mirrors the slave's own brake input from the last valid reply (a second, master-side
//   cut).
// - Units in names (ns, us, s, N·m).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "ebike/assistd/backend.hpp"
#include "ebike/link/frame.hpp"
#include "ebike/link/spidev_transport.hpp"
#include "ebike/link/transport.hpp"

namespace ebike::link {

enum class LinkTransportKind : std::uint8_t {
  Spidev,      // spidev.path on the Pi
  UnixSocket,  // connect to socket_path (a SimulatedMotorController::serve_unix peer)
  Fd,          // an already-connected stream fd (one end of a socketpair); taken over
};

struct LinkConfig {
  LinkTransportKind transport = LinkTransportKind::Spidev;
  SpidevConfig spidev{};
  std::string socket_path;
  int fd = -1;
  double period_s = 1e-3;  // the control tick
  // Stream transports: the longest read() waits for a reply, as a fraction of period_s, in
  // (0, 1]. Half a tick leaves the other half for the law.
  double reply_timeout_fraction = 0.5;
};

// What the management side sees (also for tests); a snapshot of relaxed atomics.
struct LinkStats {
  std::uint64_t exchanges = 0;
  std::uint64_t valid_frames = 0;
  std::uint64_t errors[kLinkErrorKinds] = {};  // indexed by LinkError
  std::uint64_t error_total = 0;
  std::int64_t last_exchange_ns = 0;  // duration of the last transfer
  std::int64_t max_exchange_ns = 0;
  bool last_valid = false;
  std::uint16_t peer_status = 0;  // slave_status bits of the last valid reply
  bool peer_fault = false;
  double peer_applied_torque_nm = 0.0;
};

class LinkBackend final : public assistd::Backend {
 public:
  LinkBackend(std::unique_ptr<Transport> transport, const LinkConfig& config);

  void read(assistd::BackendFrame& frame) noexcept override;
  void write(double motor_torque_nm) noexcept override;
  [[nodiscard]] assistd::BackendStatus status() const override;
  [[nodiscard]] const char* name() const noexcept override { return "link"; }

  [[nodiscard]] LinkStats stats() const noexcept;
  // The command the next exchange will send, after clamping (control thread).
  [[nodiscard]] double pending_command_nm() const noexcept { return command_nm_; }

 private:
  void fail(assistd::BackendFrame& frame, LinkError error) noexcept;

  std::unique_ptr<Transport> transport_;
  LinkConfig config_;
  std::int64_t open_ns_ = 0;
  // Control thread only.
  FrameWords tx_{};
  FrameWords rx_{};
  EchoChecker echo_{};
  std::uint16_t sequence_ = 0;
  double command_nm_ = 0.0;
  bool enabled_ = false;
  bool brake_ = false;
  // Shared with status().
  LinkErrorCounters errors_{};
  std::atomic<std::uint64_t> exchanges_{0};
  std::atomic<std::uint64_t> valid_frames_{0};
  std::atomic<std::int64_t> last_exchange_ns_{0};
  std::atomic<std::int64_t> max_exchange_ns_{0};
  std::atomic<bool> last_valid_{false};
  std::atomic<std::uint16_t> peer_status_{0};
  std::atomic<bool> peer_fault_{false};
  std::atomic<double> peer_applied_torque_nm_{0.0};
};

// Opens the configured transport (management thread). nullptr and `error` (naming the device
// or socket and the failing call) on failure.
[[nodiscard]] std::unique_ptr<assistd::Backend> make_link_backend(const LinkConfig& config,
                                                                  std::string& error);

}  // namespace ebike::link
