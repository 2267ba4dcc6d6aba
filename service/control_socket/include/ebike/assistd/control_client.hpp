// Client side of the control socket protocol (docs/control-protocol.md): connect to the
// daemon's Unix socket, send request lines, read reply and telemetry lines. Used by assistctl
// and by the tests.
//
// Conventions
// - Blocking with timeouts: every read takes a deadline, so a hung daemon gives an error, not
//   a hung command line.
// - Failures (cannot connect, connection closed, timeout, I/O error) are ControlClientError
//   with a message meant for a human (it names the socket path and, when the daemon is not
//   there, says so).
// - One thread per client object.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace ebike::assistd {

class ControlClientError : public std::runtime_error {
 public:
  enum class Kind { connect, closed, timeout, io, protocol };
  ControlClientError(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  [[nodiscard]] Kind kind() const noexcept { return kind_; }

 private:
  Kind kind_;
};

class ControlClient {
 public:
  // Throws ControlClientError(Kind::connect) when nothing listens at path.
  explicit ControlClient(const std::string& path);
  ~ControlClient();
  ControlClient(ControlClient&& other) noexcept;
  ControlClient& operator=(ControlClient&& other) noexcept;
  ControlClient(const ControlClient&) = delete;
  ControlClient& operator=(const ControlClient&) = delete;

  // Sends the bytes as they are (a newline is appended when add_newline), all of them.
  void send_raw(std::string_view bytes, bool add_newline = false);
  // The next line (without its newline), nullopt when the deadline passes first. Throws
  // Kind::closed at end of stream (any unterminated tail is dropped).
  std::optional<std::string> read_line(std::chrono::milliseconds timeout);
  // Sends request (an object) with "id" set to a fresh number and returns the reply with that
  // id, skipping telemetry lines and other replies. Throws Kind::timeout, Kind::closed,
  // Kind::protocol (a line that is not JSON).
  nlohmann::json request(nlohmann::json request, std::chrono::milliseconds timeout);

  [[nodiscard]] int fd() const noexcept { return fd_; }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::string input_;
  std::uint64_t next_id_ = 1;
};

}  // namespace ebike::assistd
