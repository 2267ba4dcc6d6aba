// The link over a byte stream — one end of a socketpair, a Unix socket to a simulated motor
// controller, or a pty — for tests and development without SPI hardware.
//
// Conventions
// - transfer(): first discards whatever is already waiting (a reply that came after an earlier
//   timeout, so replies never drift one exchange behind), then sends tx in one non-blocking
//   write and waits for exactly rx.size() words for at most reply_timeout_ns, measured from
//   the send (ppoll with the remaining time, no busy wait). A reply that does not arrive in
//   time is a Timeout; a closed peer, a short write or a read error is Io.
// - Words go MSB first. The transport owns the fd (closed in the destructor) and sets it
//   non-blocking. SIGPIPE is never raised (MSG_NOSIGNAL on sockets).
// - Units in names: ns, s.
#pragma once

#include <cstdint>
#include <string>

#include "ebike/link/transport.hpp"

namespace ebike::link {

class StreamTransport final : public Transport {
 public:
  // Takes over `fd` (a connected stream socket or a pty); reply_timeout_ns > 0.
  StreamTransport(int fd, std::int64_t reply_timeout_ns) noexcept;
  ~StreamTransport() override;

  // Connects to a Unix stream socket at `path` (a SimulatedMotorController serving it).
  // Returns -1 and sets `error` (naming the path and the call) on failure.
  [[nodiscard]] static int connect_unix(const std::string& path, std::string& error);

  [[nodiscard]] bool transfer(std::span<const std::uint16_t> tx,
                              std::span<std::uint16_t> rx) noexcept override;
  [[nodiscard]] LinkError last_error() const noexcept override { return last_error_; }
  [[nodiscard]] const char* name() const noexcept override { return "stream"; }

  [[nodiscard]] std::int64_t reply_timeout_ns() const noexcept { return reply_timeout_ns_; }
  // Bytes of late replies thrown away before a send (control thread only).
  [[nodiscard]] std::uint64_t stale_bytes_discarded() const noexcept { return stale_bytes_; }

 private:
  bool fail(LinkError error) noexcept {
    last_error_ = error;
    return false;
  }
  bool send_all(const std::uint8_t* data, std::size_t size) noexcept;

  int fd_ = -1;
  std::int64_t reply_timeout_ns_ = 0;
  bool is_socket_ = true;
  LinkError last_error_ = LinkError::None;
  std::uint64_t stale_bytes_ = 0;
};

}  // namespace ebike::link
