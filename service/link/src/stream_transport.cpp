#include "ebike/link/stream_transport.hpp"

#include <cerrno>
#include <cstring>
#include <ctime>

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

namespace ebike::link {
namespace {

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Wait for `events` on fd until the monotonic deadline. False on timeout or poll error.
bool wait_for(int fd, short events, std::int64_t deadline_ns) noexcept {
  for (;;) {
    const std::int64_t left_ns = deadline_ns - monotonic_ns();
    if (left_ns <= 0) return false;
    pollfd p{fd, events, 0};
    const timespec ts{static_cast<time_t>(left_ns / 1'000'000'000),
                      static_cast<long>(left_ns % 1'000'000'000)};
    const int r = ppoll(&p, 1, &ts, nullptr);
    if (r > 0) return true;  // ready, or HUP/ERR: the next read/write reports it
    if (r < 0 && errno != EINTR) return false;
  }
}

}  // namespace

StreamTransport::StreamTransport(int fd, std::int64_t reply_timeout_ns) noexcept
    : fd_(fd), reply_timeout_ns_(reply_timeout_ns > 0 ? reply_timeout_ns : 1) {
  if (fd_ >= 0) {
    const int flags = fcntl(fd_, F_GETFL);
    if (flags >= 0) fcntl(fd_, F_SETFL, flags | O_NONBLOCK);
    int type = 0;
    socklen_t len = sizeof type;
    is_socket_ = getsockopt(fd_, SOL_SOCKET, SO_TYPE, &type, &len) == 0;
  }
}

StreamTransport::~StreamTransport() {
  if (fd_ >= 0) ::close(fd_);
}

int StreamTransport::connect_unix(const std::string& path, std::string& error) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof addr.sun_path) {
    error = "link socket path '" + path + "': empty or longer than " +
            std::to_string(sizeof addr.sun_path - 1) + " bytes";
    return -1;
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    error = "link socket '" + path + "': socket(): " + std::strerror(errno);
    return -1;
  }
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    error = "link socket '" + path + "': connect(): " + std::strerror(errno);
    ::close(fd);
    return -1;
  }
  return fd;
}

bool StreamTransport::send_all(const std::uint8_t* data, std::size_t size) noexcept {
  // Bounded like the reply: a peer that stopped reading must not stall the control thread.
  const std::int64_t deadline_ns = monotonic_ns() + reply_timeout_ns_;
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = is_socket_ ? ::send(fd_, data + done, size - done, MSG_NOSIGNAL)
                                 : ::write(fd_, data + done, size - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      if (!wait_for(fd_, POLLOUT, deadline_ns)) return fail(LinkError::Timeout);
      continue;
    }
    return fail(LinkError::Io);
  }
  return true;
}

bool StreamTransport::transfer(std::span<const std::uint16_t> tx,
                               std::span<std::uint16_t> rx) noexcept {
  last_error_ = LinkError::None;
  if (fd_ < 0 || tx.size() != rx.size() || tx.size() > kMaxTransferWords) {
    return fail(LinkError::Io);
  }
  std::uint8_t buffer[2 * kMaxTransferWords];
  // Drop late replies of earlier exchanges. Bounded: a peer flooding us is an Io error, not a
  // reason to spin.
  for (int i = 0;; ++i) {
    const ssize_t n = ::read(fd_, buffer, sizeof buffer);
    if (n > 0) {
      stale_bytes_ += static_cast<std::uint64_t>(n);
      if (i >= 64) return fail(LinkError::Io);
      continue;
    }
    if (n == 0) return fail(LinkError::Io);  // peer closed
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) break;
    return fail(LinkError::Io);
  }

  const std::size_t bytes = 2 * tx.size();
  to_wire_bytes(tx, std::span<std::uint8_t>(buffer, bytes));
  const std::int64_t deadline_ns = monotonic_ns() + reply_timeout_ns_;
  if (!send_all(buffer, bytes)) return false;

  std::size_t got = 0;
  while (got < bytes) {
    const ssize_t n = ::read(fd_, buffer + got, bytes - got);
    if (n > 0) {
      got += static_cast<std::size_t>(n);
      continue;
    }
    if (n == 0) return fail(LinkError::Io);
    if (errno == EINTR) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) return fail(LinkError::Io);
    if (!wait_for(fd_, POLLIN, deadline_ns)) return fail(LinkError::Timeout);
  }
  from_wire_bytes(std::span<const std::uint8_t>(buffer, bytes), rx);
  return true;
}

}  // namespace ebike::link
