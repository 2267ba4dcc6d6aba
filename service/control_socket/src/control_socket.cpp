#include "ebike/assistd/control_socket.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <system_error>
#include <utility>
#include <vector>

#include "protocol.hpp"

namespace ebike::assistd {

using Clock = std::chrono::steady_clock;

nlohmann::json telemetry_to_json(const TelemetryRecord& r) {
  nlohmann::json j{
      {"cycle", r.cycle},
      {"time_us", r.time_us},
      {"wake_latency_ns", r.wake_latency_ns},
      {"pedal_torque_nm", r.pedal_torque_nm},
      {"cadence_rad_s", r.cadence_rad_s},
      {"wheel_speed_mps", r.wheel_speed_mps},
      {"strategy_torque_nm", r.strategy_torque_nm},
      {"motor_torque_nm", r.motor_torque_nm},
      {"fault_bits", r.fault_bits},
      {"strategy_generation", r.strategy_generation},
      {"limiter_state", r.limiter_state},
      {"assist_level", r.assist_level},
      {"drivetrain", r.cvt ? "cvt" : "torque"},
  };
  if (r.cvt) {
    // On a CVT loop the torque fields above carry the estimate and MG2 (docs/daemon.md), and
    // limiter_state is 1 in the CVT limiter's safe mode; these are the CVT's own.
    j["cvt"] = nlohmann::json{
        {"mg1_speed_target_rad_s", r.cvt_mg1_speed_target_rad_s},
        {"mg1_speed_requested_rad_s", r.cvt_mg1_speed_requested_rad_s},
        {"mg2_torque_nm", r.cvt_mg2_torque_nm},
        {"mg2_torque_requested_nm", r.cvt_mg2_torque_requested_nm},
        {"est_cyclist_torque_nm", r.est_cyclist_torque_nm},
        {"est_bike_speed_mps", r.est_bike_speed_mps},
        {"est_gradient_rad", r.est_gradient_rad},
        {"est_mode", r.est_mode},
        {"est_valid", r.est_valid},
        {"est_fault_bits", r.est_fault_bits},
        {"limiter_faults", r.cvt_limiter_faults},
        {"mg1_torque_cap_nm", r.cvt_mg1_torque_cap_nm},
        {"mg1_torque_cap_state", mg1_cap_state_name(r.cvt_mg1_torque_cap_state)},
    };
  }
  return j;
}

namespace {

constexpr std::size_t kReadChunk = 16 * 1024;
// Bytes read from one client per loop iteration: a client that floods the socket cannot keep
// the thread from serving the others.
constexpr std::size_t kReadBudget = 256 * 1024;
// Records taken from the source per iteration, for the same reason.
constexpr std::size_t kTelemetryBudget = 4096;
constexpr std::chrono::milliseconds kAcceptPause{100};

std::system_error os_error(int err, const std::string& what) {
  return std::system_error(err, std::generic_category(), what);
}

class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() { reset(); }
  Fd(Fd&& o) noexcept : fd_(std::exchange(o.fd_, -1)) {}
  Fd& operator=(Fd&& o) noexcept {
    if (this != &o) {
      reset();
      fd_ = std::exchange(o.fd_, -1);
    }
    return *this;
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  void reset() noexcept {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  [[nodiscard]] int get() const noexcept { return fd_; }

 private:
  int fd_ = -1;
};

sockaddr_un make_address(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  // Leave room for the terminating NUL: a path that does not fit would be bound truncated.
  if (path.empty() || path.size() >= sizeof(addr.sun_path)) {
    throw std::runtime_error("control socket path \"" + path + "\" must be 1 to " +
                             std::to_string(sizeof(addr.sun_path) - 1) + " bytes long");
  }
  std::memcpy(addr.sun_path, path.data(), path.size());
  return addr;
}

// Refuses a path that holds anything but a dead socket; removes a dead one (a daemon that
// crashed leaves its socket file behind, and bind() would fail on it forever).
void clear_stale_socket(const std::string& path, const sockaddr_un& addr) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) return;
    throw os_error(errno, "control socket path \"" + path + "\"");
  }
  if (!S_ISSOCK(st.st_mode)) {
    throw std::runtime_error("control socket path \"" + path +
                             "\" exists and is not a socket; refusing to replace it");
  }
  // Non-blocking probe: a live server whose backlog is full answers EAGAIN instead of making
  // us wait, and counts as live.
  Fd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (probe.get() < 0) throw os_error(errno, "socket()");
  if (::connect(probe.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) == 0 ||
      errno == EAGAIN || errno == EINPROGRESS) {
    throw std::runtime_error("control socket \"" + path +
                             "\" is in use: another server is listening on it");
  }
  if (errno != ECONNREFUSED) {
    throw os_error(errno, "probing existing control socket \"" + path + "\"");
  }
  if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
    throw os_error(errno, "removing stale control socket \"" + path + "\"");
  }
}

struct Client {
  Fd fd;
  std::uint64_t serial = 0;
  std::string input;
  std::size_t scanned = 0;  // bytes of input already searched for '\n'
  std::string output;
  std::size_t output_offset = 0;
  bool closing = false;  // no more reading: close once output is flushed or at the deadline
  bool dead = false;     // close at the end of this iteration, no flush
  Clock::time_point close_deadline{};
  std::string close_reason;

  bool subscribed = false;
  detail::SubscribeOptions subscription;
  std::uint64_t offered = 0;  // records offered since subscribe (for decimation)
  bool has_last_sent = false;
  std::uint64_t last_sent_time_us = 0;
  std::uint64_t dropped = 0;

  [[nodiscard]] std::size_t pending() const noexcept { return output.size() - output_offset; }
};

struct AtomicStats {
  std::atomic<std::uint64_t> clients{0};
  std::atomic<std::uint64_t> accepted{0};
  std::atomic<std::uint64_t> refused_max_clients{0};
  std::atomic<std::uint64_t> requests{0};
  std::atomic<std::uint64_t> error_replies{0};
  std::atomic<std::uint64_t> disconnected_oversize{0};
  std::atomic<std::uint64_t> disconnected_overflow{0};
  std::atomic<std::uint64_t> telemetry_records{0};
  std::atomic<std::uint64_t> telemetry_sent{0};
  std::atomic<std::uint64_t> telemetry_dropped{0};
};

void bump(std::atomic<std::uint64_t>& counter, std::uint64_t n = 1) noexcept {
  counter.fetch_add(n, std::memory_order_relaxed);
}

}  // namespace

struct ControlSocketServer::Impl {
  Impl(ControlHandler& h, ControlSocketConfig c, TelemetrySource* t, std::atomic<bool>& r)
      : handler(h), config(std::move(c)), telemetry(t), running(r) {}

  ControlHandler& handler;
  const ControlSocketConfig config;
  TelemetrySource* const telemetry;
  std::atomic<bool>& running;

  Fd listen_fd;
  Fd wake_fd;
  dev_t socket_dev = 0;
  ino_t socket_ino = 0;
  std::atomic<bool> stop_requested{false};
  AtomicStats stats;

  std::vector<std::unique_ptr<Client>> clients;
  std::uint64_t next_serial = 1;
  std::uint64_t upstream_dropped_seen = 0;
  Clock::time_point accept_paused_until{};

  void log(const std::string& message) const {
    if (config.log) config.log(message);
  }

  void remove_socket_file() const {
    // Only if the file is still the one we bound: a successor daemon may have replaced it.
    struct stat st {};
    if (::lstat(config.path.c_str(), &st) == 0 && st.st_dev == socket_dev &&
        st.st_ino == socket_ino) {
      ::unlink(config.path.c_str());
    }
  }

  void run() noexcept;
  void loop_once();
  int poll_timeout_ms(Clock::time_point now) const;
  void accept_clients();
  void read_client(Client& c);
  void process_lines(Client& c);
  void handle_line(Client& c, std::string_view line);
  void queue_reply(Client& c, const std::string& line);
  void begin_close(Client& c, std::string reason);
  void flush(Client& c);
  void drain_telemetry();
  void reap(Clock::time_point now);
};

void ControlSocketServer::Impl::run() noexcept {
  try {
    while (!stop_requested.load(std::memory_order_acquire)) loop_once();
  } catch (const std::exception& e) {
    // Only resource exhaustion gets here (per-client failures are handled per client); the
    // daemon sees running() turn false.
    log(std::string("server thread failed: ") + e.what());
  }
  for (auto& c : clients) {
    try {
      flush(*c);  // best effort: a reply to "shutdown" should reach its client
    } catch (...) {
    }
  }
  clients.clear();
  stats.clients.store(0, std::memory_order_relaxed);
  listen_fd.reset();
  remove_socket_file();
  running.store(false, std::memory_order_release);
}

int ControlSocketServer::Impl::poll_timeout_ms(Clock::time_point now) const {
  using std::chrono::milliseconds;
  std::optional<Clock::time_point> wake;
  auto earliest = [&wake](Clock::time_point t) {
    if (!wake || t < *wake) wake = t;
  };
  if (telemetry != nullptr) earliest(now + config.telemetry_poll_interval);
  for (const auto& c : clients) {
    if (c->closing) earliest(c->close_deadline);
  }
  if (accept_paused_until > now) earliest(accept_paused_until);
  if (!wake) return -1;
  const auto ms = std::chrono::ceil<milliseconds>(*wake - now).count();
  return static_cast<int>(std::clamp<std::int64_t>(ms, 0, 60'000));
}

void ControlSocketServer::Impl::loop_once() {
  std::vector<pollfd> fds;
  fds.reserve(clients.size() + 2);
  fds.push_back({wake_fd.get(), POLLIN, 0});
  const Clock::time_point before = Clock::now();
  const bool accepting = accept_paused_until <= before;
  fds.push_back({accepting ? listen_fd.get() : -1, POLLIN, 0});
  for (const auto& c : clients) {
    short events = 0;
    if (!c->closing) events |= POLLIN;
    if (c->pending() > 0) events |= POLLOUT;
    fds.push_back({c->fd.get(), events, 0});
  }
  const std::size_t polled_clients = clients.size();

  if (::poll(fds.data(), fds.size(), poll_timeout_ms(before)) < 0) {
    if (errno == EINTR) return;
    throw os_error(errno, "poll()");
  }
  if ((fds[0].revents & POLLIN) != 0) {
    std::uint64_t value = 0;
    [[maybe_unused]] const ssize_t n = ::read(wake_fd.get(), &value, sizeof(value));
  }
  if (stop_requested.load(std::memory_order_acquire)) return;
  if ((fds[1].revents & POLLIN) != 0) accept_clients();

  for (std::size_t i = 0; i < polled_clients; ++i) {
    Client& c = *clients[i];
    const short revents = fds[i + 2].revents;
    if (revents == 0 || c.dead) continue;
    try {
      if (!c.closing && (revents & (POLLIN | POLLHUP | POLLERR)) != 0) {
        read_client(c);
      } else if (c.closing && (revents & (POLLHUP | POLLERR)) != 0) {
        c.dead = true;  // the peer is gone: nothing left to flush to
      }
    } catch (const std::exception& e) {
      c.dead = true;
      c.close_reason = std::string("internal error: ") + e.what();
    }
  }

  drain_telemetry();
  // Flush everything queued in this iteration now rather than waiting for POLLOUT: most replies
  // fit the socket buffer, so a request is answered in one loop turn.
  for (auto& c : clients) {
    if (!c->dead && c->pending() > 0) flush(*c);
  }
  reap(Clock::now());
}

void ControlSocketServer::Impl::accept_clients() {
  for (;;) {
    Fd fd(::accept4(listen_fd.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
    if (fd.get() < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      // Out of descriptors or memory: the listening socket stays readable, so stop polling it
      // for a moment instead of spinning.
      log(std::string("accept failed: ") + std::strerror(errno));
      accept_paused_until = Clock::now() + kAcceptPause;
      return;
    }
    const std::uint64_t serial = next_serial++;
    std::string who = "client " + std::to_string(serial);
    ucred cred{};
    socklen_t len = sizeof(cred);
    if (::getsockopt(fd.get(), SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0) {
      who += " (pid " + std::to_string(cred.pid) + ", uid " + std::to_string(cred.uid) + ")";
    }
    if (clients.size() >= config.max_clients) {
      const std::string line = detail::encode_error(
          nullptr, "too many clients (at most " + std::to_string(config.max_clients) + ")");
      [[maybe_unused]] const ssize_t n =
          ::send(fd.get(), line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      bump(stats.refused_max_clients);
      log("refused " + who + ": too many clients");
      continue;
    }
    auto c = std::make_unique<Client>();
    c->fd = std::move(fd);
    c->serial = serial;
    clients.push_back(std::move(c));
    bump(stats.accepted);
    stats.clients.store(clients.size(), std::memory_order_relaxed);
    log(who + " connected");
  }
}

void ControlSocketServer::Impl::read_client(Client& c) {
  char buffer[kReadChunk];
  std::size_t budget = kReadBudget;
  while (budget > 0 && !c.closing && !c.dead) {
    const ssize_t n = ::recv(c.fd.get(), buffer, sizeof(buffer), 0);
    if (n > 0) {
      const auto got = static_cast<std::size_t>(n);
      c.input.append(buffer, got);
      budget -= std::min(budget, got);
      process_lines(c);
      continue;
    }
    if (n == 0) {
      // End of stream: answer what was complete, then close (bytes after the last newline are
      // not a request).
      begin_close(c, "closed by the client");
      return;
    }
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return;
    c.dead = true;
    c.close_reason = std::string("read error: ") + std::strerror(errno);
    return;
  }
}

void ControlSocketServer::Impl::process_lines(Client& c) {
  std::size_t consumed = 0;
  while (!c.closing && !c.dead) {
    const std::size_t nl = c.input.find('\n', std::max(c.scanned, consumed));
    if (nl == std::string::npos) {
      c.scanned = c.input.size();
      if (c.input.size() - consumed > config.max_line_bytes) {
        begin_close(c, "request line too long");
        queue_reply(c, detail::encode_error(nullptr, "request line longer than " +
                                                         std::to_string(config.max_line_bytes) +
                                                         " bytes; closing the connection"));
        bump(stats.error_replies);
        bump(stats.disconnected_oversize);
        c.input.clear();
        c.scanned = 0;
        return;
      }
      break;
    }
    std::string_view line(c.input.data() + consumed, nl - consumed);
    consumed = nl + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);  // tolerate CRLF
    if (line.size() > config.max_line_bytes) {
      consumed = c.input.size();
      begin_close(c, "request line too long");
      queue_reply(c, detail::encode_error(nullptr, "request line longer than " +
                                                       std::to_string(config.max_line_bytes) +
                                                       " bytes; closing the connection"));
      bump(stats.error_replies);
      bump(stats.disconnected_oversize);
      break;
    }
    handle_line(c, line);
  }
  if (c.closing || c.dead) {
    c.input.clear();
    c.scanned = 0;
    return;
  }
  c.input.erase(0, consumed);
  c.scanned = c.scanned > consumed ? c.scanned - consumed : 0;
}

void ControlSocketServer::Impl::handle_line(Client& c, std::string_view line) {
  const auto first = line.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return;  // blank lines are not requests
  bump(stats.requests);
  detail::ParseOutcome outcome = detail::parse_request(line);
  if (!outcome.request) {
    bump(stats.error_replies);
    queue_reply(c, detail::encode_error(outcome.id, outcome.error));
    return;
  }
  const detail::Request& request = *outcome.request;
  switch (request.command) {
    case detail::Command::subscribe: {
      if (telemetry == nullptr) {
        bump(stats.error_replies);
        queue_reply(c, detail::encode_error(request.id, "subscribe: no telemetry source"));
        return;
      }
      c.subscribed = true;
      c.subscription = request.subscribe;
      c.offered = 0;
      c.has_last_sent = false;
      c.dropped = 0;
      nlohmann::json result{{"subscribed", true}, {"decimate", c.subscription.decimate}};
      result["max_rate_hz"] = c.subscription.max_rate_hz > 0.0
                                  ? nlohmann::json(c.subscription.max_rate_hz)
                                  : nlohmann::json(nullptr);
      queue_reply(c, detail::encode_reply(request.id, ControlReply::success(std::move(result))));
      return;
    }
    case detail::Command::unsubscribe: {
      nlohmann::json result{{"subscribed", false}, {"dropped", c.dropped}};
      c.subscribed = false;
      queue_reply(c, detail::encode_reply(request.id, ControlReply::success(std::move(result))));
      return;
    }
    default: {
      const ControlReply reply = detail::dispatch(request, handler);
      if (!reply.ok) bump(stats.error_replies);
      queue_reply(c, detail::encode_reply(request.id, reply));
      return;
    }
  }
}

void ControlSocketServer::Impl::queue_reply(Client& c, const std::string& line) {
  if (c.dead) return;
  c.output += line;
  if (c.pending() > config.max_output_bytes) {
    // It sends requests but does not read the replies: keeping them would grow without bound.
    c.dead = true;
    c.close_reason = "reply queue over " + std::to_string(config.max_output_bytes) +
                     " bytes (client not reading)";
    bump(stats.disconnected_overflow);
  }
}

void ControlSocketServer::Impl::begin_close(Client& c, std::string reason) {
  if (c.closing) return;
  c.closing = true;
  c.subscribed = false;
  c.close_deadline = Clock::now() + config.close_linger;
  c.close_reason = std::move(reason);
}

void ControlSocketServer::Impl::flush(Client& c) {
  while (c.pending() > 0 && !c.dead) {
    const ssize_t n = ::send(c.fd.get(), c.output.data() + c.output_offset, c.pending(),
                             MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      c.output_offset += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    c.dead = true;
    c.close_reason = std::string("write error: ") + std::strerror(errno);
  }
  if (c.output_offset == c.output.size()) {
    c.output.clear();
    c.output_offset = 0;
  } else if (c.output_offset > 64 * 1024 && c.output_offset > c.output.size() / 2) {
    c.output.erase(0, c.output_offset);
    c.output_offset = 0;
  }
}

void ControlSocketServer::Impl::drain_telemetry() {
  if (telemetry == nullptr) return;
  const std::uint64_t upstream = telemetry->upstream_dropped();
  if (upstream > upstream_dropped_seen) {
    const std::uint64_t lost = upstream - upstream_dropped_seen;
    for (auto& c : clients) {
      if (c->subscribed) c->dropped += lost;
    }
  }
  upstream_dropped_seen = upstream;

  for (std::size_t taken = 0; taken < kTelemetryBudget; ++taken) {
    const std::optional<TelemetryRecord> record = telemetry->poll();
    if (!record) break;
    bump(stats.telemetry_records);
    std::string body;  // serialised once, on the first subscriber that takes it
    for (auto& cp : clients) {
      Client& c = *cp;
      if (!c.subscribed || c.closing || c.dead) continue;
      if (c.offered++ % c.subscription.decimate != 0) continue;
      if (c.subscription.max_rate_hz > 0.0 && c.has_last_sent &&
          record->time_us >= c.last_sent_time_us) {
        const double elapsed_us = static_cast<double>(record->time_us - c.last_sent_time_us);
        if (elapsed_us < 1e6 / c.subscription.max_rate_hz) continue;
      }
      if (c.pending() >= config.telemetry_output_bytes) {
        ++c.dropped;
        bump(stats.telemetry_dropped);
        continue;
      }
      if (body.empty()) body = detail::dump_line(telemetry_to_json(*record));
      c.output += "{\"telemetry\":";
      c.output += body;
      c.output += ",\"dropped\":";
      c.output += std::to_string(c.dropped);
      c.output += "}\n";
      c.has_last_sent = true;
      c.last_sent_time_us = record->time_us;
      bump(stats.telemetry_sent);
    }
  }
}

void ControlSocketServer::Impl::reap(Clock::time_point now) {
  const auto before = clients.size();
  std::erase_if(clients, [&](const std::unique_ptr<Client>& c) {
    const bool done = c->dead || (c->closing && (c->pending() == 0 || now >= c->close_deadline));
    if (done) {
      log("client " + std::to_string(c->serial) + " disconnected" +
          (c->close_reason.empty() ? std::string() : ": " + c->close_reason));
    }
    return done;
  });
  if (clients.size() != before) stats.clients.store(clients.size(), std::memory_order_relaxed);
}

ControlSocketServer::ControlSocketServer(ControlHandler& handler, ControlSocketConfig config,
                                         TelemetrySource* telemetry)
    : impl_(std::make_unique<Impl>(handler, std::move(config), telemetry, running_)) {}

ControlSocketServer::~ControlSocketServer() {
  stop();
  if (thread_.joinable()) thread_.join();
}

const std::string& ControlSocketServer::path() const noexcept { return impl_->config.path; }

void ControlSocketServer::start() {
  Impl& s = *impl_;
  if (thread_.joinable() || s.listen_fd.get() >= 0 || s.stop_requested.load()) {
    throw std::logic_error("ControlSocketServer::start() called twice or after stop()");
  }
  if (s.config.max_clients == 0 || s.config.max_line_bytes == 0) {
    throw std::invalid_argument("control socket: max_clients and max_line_bytes must be > 0");
  }
  const sockaddr_un addr = make_address(s.config.path);
  clear_stale_socket(s.config.path, addr);

  Fd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (fd.get() < 0) throw os_error(errno, "socket()");
  if (::bind(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    throw os_error(errno, "binding control socket \"" + s.config.path + "\"");
  }
  // From here on the file exists: remove it on every failure path.
  auto fail = [&](int err, const std::string& what) {
    ::unlink(s.config.path.c_str());
    return os_error(err, what);
  };
  // The mode is set before listen(): until then a connect() is refused whatever the mode the
  // process umask gave the file, so there is no window in which others can connect, and the
  // process-wide umask (shared with the daemon's other threads) is never touched.
  struct stat bound {};
  if (::lstat(s.config.path.c_str(), &bound) != 0 || !S_ISSOCK(bound.st_mode)) {
    // Someone swapped the file between bind() and here: do not chmod what it now names.
    throw fail(EEXIST, "control socket \"" + s.config.path + "\" was replaced while starting");
  }
  if (::chmod(s.config.path.c_str(), 0660) != 0) {
    throw fail(errno, "chmod 0660 \"" + s.config.path + "\"");
  }
  struct stat st {};
  if (::lstat(s.config.path.c_str(), &st) != 0) throw fail(errno, "stat \"" + s.config.path + "\"");
  const int backlog = static_cast<int>(std::min<std::size_t>(s.config.max_clients, 128));
  if (::listen(fd.get(), backlog) != 0) throw fail(errno, "listen \"" + s.config.path + "\"");
  Fd wake(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (wake.get() < 0) throw fail(errno, "eventfd()");

  s.socket_dev = st.st_dev;
  s.socket_ino = st.st_ino;
  s.listen_fd = std::move(fd);
  s.wake_fd = std::move(wake);
  running_.store(true, std::memory_order_release);
  try {
    thread_ = std::thread([&s] { s.run(); });
  } catch (...) {
    running_.store(false, std::memory_order_release);
    s.listen_fd.reset();
    ::unlink(s.config.path.c_str());
    throw;
  }
  s.log("listening on " + s.config.path);
}

void ControlSocketServer::stop() {
  Impl& s = *impl_;
  s.stop_requested.store(true, std::memory_order_release);
  if (s.wake_fd.get() >= 0) {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(s.wake_fd.get(), &one, sizeof(one));
  }
  if (!thread_.joinable() || std::this_thread::get_id() == thread_.get_id()) return;
  thread_.join();
}

ControlSocketStats ControlSocketServer::stats() const noexcept {
  const AtomicStats& a = impl_->stats;
  auto get = [](const std::atomic<std::uint64_t>& v) { return v.load(std::memory_order_relaxed); };
  ControlSocketStats out;
  out.clients = get(a.clients);
  out.accepted = get(a.accepted);
  out.refused_max_clients = get(a.refused_max_clients);
  out.requests = get(a.requests);
  out.error_replies = get(a.error_replies);
  out.disconnected_oversize = get(a.disconnected_oversize);
  out.disconnected_overflow = get(a.disconnected_overflow);
  out.telemetry_records = get(a.telemetry_records);
  out.telemetry_sent = get(a.telemetry_sent);
  out.telemetry_dropped = get(a.telemetry_dropped);
  return out;
}

}  // namespace ebike::assistd
