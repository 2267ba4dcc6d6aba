// The daemon's control socket: a Unix domain stream socket speaking line-delimited JSON
// (docs/control-protocol.md). It parses and validates each request, calls the daemon through
// ControlHandler, and streams telemetry to subscribers from a TelemetrySource.
//
// Conventions
// - One management thread (started by start(), stopped by stop()) owns every socket: poll(2)
//   over the listening socket, a wake-up eventfd and non-blocking client sockets. It never
//   touches the control loop thread; the only things it calls are ControlHandler (whose calls
//   must be bounded in time, see control.hpp) and TelemetrySource::poll() (which must not
//   block).
// - Bounded everything: at most max_clients connections, max_line_bytes per request line (a
//   longer line gets an error reply and the connection is closed), max_output_bytes queued per
//   client (beyond that the client is not reading its replies and is disconnected). Telemetry
//   is never queued beyond telemetry_output_bytes: a subscriber that does not keep up loses
//   records (counted, and reported in its stream as "dropped"), it never slows anyone else.
// - No TCP, ever: access control is the socket file's mode (0660) and its directory.
// - Errors at start() are exceptions (std::system_error for OS errors, std::runtime_error for
//   a refused path) so the daemon can refuse to start with a clear message; after start()
//   nothing a client sends can throw out of the server thread.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>

#include <nlohmann/json.hpp>

#include "ebike/assistd/control.hpp"
#include "ebike/assistd/telemetry.hpp"

namespace ebike::assistd {

inline constexpr const char* kDefaultControlSocketPath = "/run/assistd/assistd.sock";

// Where subscribers' telemetry comes from. The daemon implements or adapts it (for instance a
// telemetry hub subscription backed by an SpscRing, see RingTelemetrySource).
class TelemetrySource {
 public:
  virtual ~TelemetrySource() = default;
  TelemetrySource() = default;
  TelemetrySource(const TelemetrySource&) = delete;
  TelemetrySource& operator=(const TelemetrySource&) = delete;

  // Server thread only, every telemetry_poll_interval (and until it returns nullopt): the next
  // record, or nullopt when none is ready. Must not block. The server drains it even with no
  // subscriber, so an upstream ring never fills because nobody is watching.
  virtual std::optional<TelemetryRecord> poll() = 0;
  // Records lost before they reached this source (e.g. the ring was full); monotonic. Every
  // subscriber's "dropped" count includes the upstream losses that happened while it was
  // subscribed.
  [[nodiscard]] virtual std::uint64_t upstream_dropped() const { return 0; }
};

// Adapter: the server is the consumer of an SpscRing whose producer is the control thread (or a
// hub thread). The ring must outlive the server.
class RingTelemetrySource final : public TelemetrySource {
 public:
  explicit RingTelemetrySource(SpscRing<TelemetryRecord>& ring) : ring_(ring) {}
  std::optional<TelemetryRecord> poll() override {
    TelemetryRecord record;
    if (ring_.pop(record)) return record;
    return std::nullopt;
  }
  [[nodiscard]] std::uint64_t upstream_dropped() const override { return ring_.dropped(); }

 private:
  SpscRing<TelemetryRecord>& ring_;
};

struct ControlSocketConfig {
  std::string path = kDefaultControlSocketPath;
  std::size_t max_clients = 16;
  std::size_t max_line_bytes = 64 * 1024;          // request line, newline excluded
  std::size_t max_output_bytes = 256 * 1024;       // queued replies beyond this: disconnect
  std::size_t telemetry_output_bytes = 64 * 1024;  // queued output above this: drop telemetry
  std::chrono::milliseconds telemetry_poll_interval{5};
  std::chrono::milliseconds close_linger{1000};  // flushing a last reply before close
  // Connection events (accepted, refused, closed and why), on the server thread, without a
  // prefix (the daemon adds its own). Optional.
  std::function<void(std::string_view)> log;
};

// Counters, readable from any thread while the server runs.
struct ControlSocketStats {
  std::uint64_t clients = 0;  // connected now
  std::uint64_t accepted = 0;
  std::uint64_t refused_max_clients = 0;
  std::uint64_t requests = 0;  // lines handled (valid or not)
  std::uint64_t error_replies = 0;
  std::uint64_t disconnected_oversize = 0;  // line longer than max_line_bytes
  std::uint64_t disconnected_overflow = 0;  // reply queue over max_output_bytes
  std::uint64_t telemetry_records = 0;      // taken from the source
  std::uint64_t telemetry_sent = 0;         // lines queued to subscribers
  std::uint64_t telemetry_dropped = 0;      // per-subscriber drops (slow reader), summed
};

// One record as the protocol streams it (field names as TelemetryRecord).
[[nodiscard]] nlohmann::json telemetry_to_json(const TelemetryRecord& record);

class ControlSocketServer {
 public:
  // handler (and telemetry, when given) must outlive the server.
  ControlSocketServer(ControlHandler& handler, ControlSocketConfig config,
                      TelemetrySource* telemetry = nullptr);
  ~ControlSocketServer();  // stop()
  ControlSocketServer(const ControlSocketServer&) = delete;
  ControlSocketServer& operator=(const ControlSocketServer&) = delete;

  // Creates the socket file (mode 0660; a stale socket file nobody listens on is replaced; a
  // live socket or a non-socket file at the path is refused) and starts the server thread.
  // Throws on failure, leaving nothing behind. Call once (a stopped server does not restart).
  void start();
  // Closes every connection (after a best-effort flush of queued replies), joins the server
  // thread and removes the socket file if it is still ours. Idempotent; from any thread. Called
  // from the server thread itself (i.e. from inside a ControlHandler call) it only asks the
  // thread to finish; the destructor (or a later stop() from another thread) joins it.
  void stop();

  [[nodiscard]] bool running() const noexcept { return running_.load(std::memory_order_acquire); }
  [[nodiscard]] ControlSocketStats stats() const noexcept;
  [[nodiscard]] const std::string& path() const noexcept;

 private:
  struct Impl;  // the server thread's state (src/control_socket.cpp)
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  std::atomic<bool> running_{false};
};

}  // namespace ebike::assistd
