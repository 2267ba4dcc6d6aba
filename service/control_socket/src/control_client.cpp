#include "ebike/assistd/control_client.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

#include "protocol.hpp"

namespace ebike::assistd {
namespace {

using Clock = std::chrono::steady_clock;
using Kind = ControlClientError::Kind;

std::string errno_text(int err) { return std::strerror(err); }

}  // namespace

ControlClient::ControlClient(const std::string& path) : path_(path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof(addr.sun_path)) {
    throw ControlClientError(Kind::connect, "socket path \"" + path + "\" is empty or too long");
  }
  std::memcpy(addr.sun_path, path.data(), path.size());
  fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw ControlClientError(Kind::connect, "socket(): " + errno_text(errno));
  if (::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    std::string message = "cannot connect to " + path + ": " + errno_text(err);
    if (err == ENOENT || err == ECONNREFUSED) message += " (is assistd running?)";
    if (err == EACCES) message += " (are you in the daemon's group?)";
    throw ControlClientError(Kind::connect, message);
  }
}

ControlClient::~ControlClient() {
  if (fd_ >= 0) ::close(fd_);
}

ControlClient::ControlClient(ControlClient&& other) noexcept
    : path_(std::move(other.path_)),
      fd_(std::exchange(other.fd_, -1)),
      input_(std::move(other.input_)),
      next_id_(other.next_id_) {}

ControlClient& ControlClient::operator=(ControlClient&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(other.path_);
    fd_ = std::exchange(other.fd_, -1);
    input_ = std::move(other.input_);
    next_id_ = other.next_id_;
  }
  return *this;
}

void ControlClient::send_raw(std::string_view bytes, bool add_newline) {
  std::string owned;
  if (add_newline) {
    owned.reserve(bytes.size() + 1);
    owned.append(bytes);
    owned += '\n';
    bytes = owned;
  }
  while (!bytes.empty()) {
    const ssize_t n = ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EPIPE || errno == ECONNRESET) {
        throw ControlClientError(Kind::closed, "the daemon closed the connection (" + path_ + ")");
      }
      throw ControlClientError(Kind::io, "sending to " + path_ + ": " + errno_text(errno));
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
}

std::optional<std::string> ControlClient::read_line(std::chrono::milliseconds timeout) {
  const Clock::time_point deadline = Clock::now() + timeout;
  for (;;) {
    if (const auto nl = input_.find('\n'); nl != std::string::npos) {
      std::string line = input_.substr(0, nl);
      input_.erase(0, nl + 1);
      return line;
    }
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) return std::nullopt;
    pollfd pfd{fd_, POLLIN, 0};
    const int ready =
        ::poll(&pfd, 1, static_cast<int>(std::min<std::int64_t>(left.count(), 60'000)));
    if (ready < 0) {
      if (errno == EINTR) continue;
      throw ControlClientError(Kind::io, "poll(): " + errno_text(errno));
    }
    if (ready == 0) continue;  // re-check the deadline
    char buffer[16 * 1024];
    const ssize_t n = ::recv(fd_, buffer, sizeof(buffer), MSG_DONTWAIT);
    if (n > 0) {
      input_.append(buffer, static_cast<std::size_t>(n));
      continue;
    }
    if (n == 0 || errno == ECONNRESET) {
      throw ControlClientError(Kind::closed, "the daemon closed the connection (" + path_ + ")");
    }
    if (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK) continue;
    throw ControlClientError(Kind::io, "reading from " + path_ + ": " + errno_text(errno));
  }
}

nlohmann::json ControlClient::request(nlohmann::json request, std::chrono::milliseconds timeout) {
  const std::uint64_t id = next_id_++;
  request["id"] = id;
  send_raw(detail::dump_line(request), true);
  const Clock::time_point deadline = Clock::now() + timeout;
  std::string unattributed_error;  // the last error reply without an id (see below)
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    std::optional<std::string> line;
    try {
      line = read_line(std::max(left, std::chrono::milliseconds(0)));
    } catch (const ControlClientError& e) {
      // A server that refuses the connection (too many clients, oversize line) says why in an
      // error reply without an id and then closes: report that reason, not just "closed".
      if (e.kind() != Kind::closed || unattributed_error.empty()) throw;
      throw ControlClientError(Kind::closed, std::string(e.what()) + ": " + unattributed_error);
    }
    if (!line) {
      throw ControlClientError(Kind::timeout, "no reply from the daemon within " +
                                                  std::to_string(timeout.count()) + " ms");
    }
    nlohmann::json reply = nlohmann::json::parse(*line, nullptr, false);
    if (reply.is_discarded() || !reply.is_object()) {
      throw ControlClientError(Kind::protocol, "the daemon sent a line that is not a JSON object");
    }
    if (reply.contains("telemetry")) continue;
    const auto it = reply.find("id");
    if (it != reply.end() && *it == id) return reply;
    if ((it == reply.end() || it->is_null()) && reply.contains("error") &&
        reply["error"].is_string()) {
      unattributed_error = reply["error"].get<std::string>();
    }
  }
}

}  // namespace ebike::assistd
