#include "ebike/link/simulated_motor_controller.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <ctime>
#include <limits>

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include "ebike/link/transport.hpp"
#include "ebike/sim/simulator.hpp"

namespace ebike::link {
namespace {

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

constexpr std::int64_t kMaxPollNs = 1'000'000;  // how late stop() is noticed, at worst

sim::Scenario peer_scenario(const PeerConfig& config) {
  if (config.scenario) return *config.scenario;
  sim::Scenario s = sim::ho_30s_30cpm_scenario();
  s.duration_s = std::numeric_limits<double>::max();  // a bench peer does not end its ride
  return s;
}

void set_nonblocking(int fd) noexcept {
  const int flags = fcntl(fd, F_GETFL);
  if (flags >= 0) fcntl(fd, F_SETFL, flags | O_NONBLOCK);
}

}  // namespace

struct SimulatedMotorController::Shared {
  explicit Shared(const sim::Scenario& scenario) : simulator(scenario) {}
  sim::Simulator simulator;  // peer thread only
  std::atomic<bool> connected{false};
  std::atomic<bool> awaiting_master{true};
  std::atomic<bool> torque_zeroed{false};
  std::atomic<double> applied_torque_nm{0.0};
  std::atomic<double> commanded_torque_nm{0.0};
  std::atomic<std::uint64_t> frames_accepted{0};
  std::atomic<std::uint64_t> frames_rejected{0};
  std::atomic<std::uint64_t> deadline_cuts{0};
  std::atomic<std::uint64_t> resumes{0};
  std::atomic<std::uint64_t> interrupts{0};
  std::atomic<std::uint32_t> last_between{0};
  std::atomic<std::uint32_t> max_between{0};
  std::atomic<std::int64_t> last_valid_frame_ns{0};
  std::atomic<std::int64_t> last_cut_ns{0};
  std::atomic<std::int64_t> last_cut_after_frame_ns{0};
  std::atomic<std::int64_t> last_resume_ns{0};
};

SimulatedMotorController::SimulatedMotorController(int fd, const PeerConfig& config)
    : SimulatedMotorController(fd, -1, std::string(), config) {}

SimulatedMotorController::SimulatedMotorController(int conn_fd, int listen_fd,
                                                   std::string listen_path,
                                                   const PeerConfig& config)
    : config_(config),
      conn_fd_(conn_fd),
      listen_fd_(listen_fd),
      listen_path_(std::move(listen_path)),
      shared_(std::make_unique<Shared>(peer_scenario(config))) {
  if (conn_fd_ >= 0) set_nonblocking(conn_fd_);
  if (listen_fd_ >= 0) set_nonblocking(listen_fd_);
  thread_ = std::thread([this] { run(); });
}

std::unique_ptr<SimulatedMotorController> SimulatedMotorController::serve_unix(
    const std::string& path, const PeerConfig& config, std::string& error) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof addr.sun_path) {
    error = "peer socket path '" + path + "': empty or too long";
    return nullptr;
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    error = "peer socket '" + path + "': socket(): " + std::strerror(errno);
    return nullptr;
  }
  // A socket file left by an earlier peer is replaced; anything else at the path is refused, so
  // a mistyped argument never deletes a file.
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) {
      error = "peer socket '" + path + "': exists and is not a socket";
      ::close(fd);
      return nullptr;
    }
    ::unlink(path.c_str());
  }
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 ||
      ::listen(fd, 1) != 0) {
    error = "peer socket '" + path + "': bind()/listen(): " + std::strerror(errno);
    ::close(fd);
    return nullptr;
  }
  return std::unique_ptr<SimulatedMotorController>(
      new SimulatedMotorController(-1, fd, path, config));
}

SimulatedMotorController::~SimulatedMotorController() {
  stop();
  if (conn_fd_ >= 0) ::close(conn_fd_);
  if (listen_fd_ >= 0) {
    ::close(listen_fd_);
    ::unlink(listen_path_.c_str());
  }
}

void SimulatedMotorController::stop() noexcept {
  stop_.store(true, std::memory_order_relaxed);
  if (thread_.joinable()) thread_.join();
}

PeerSnapshot SimulatedMotorController::snapshot() const noexcept {
  const Shared& s = *shared_;
  PeerSnapshot out;
  out.connected = s.connected.load(std::memory_order_relaxed);
  out.awaiting_master = s.awaiting_master.load(std::memory_order_relaxed);
  out.torque_zeroed = s.torque_zeroed.load(std::memory_order_relaxed);
  out.fault = fault_.load(std::memory_order_relaxed);
  out.applied_torque_nm = s.applied_torque_nm.load(std::memory_order_relaxed);
  out.commanded_torque_nm = s.commanded_torque_nm.load(std::memory_order_relaxed);
  out.frames_accepted = s.frames_accepted.load(std::memory_order_relaxed);
  out.frames_rejected = s.frames_rejected.load(std::memory_order_relaxed);
  out.deadline_cuts = s.deadline_cuts.load(std::memory_order_relaxed);
  out.resumes = s.resumes.load(std::memory_order_relaxed);
  out.interrupts = s.interrupts.load(std::memory_order_relaxed);
  out.last_interrupts_between_frames = s.last_between.load(std::memory_order_relaxed);
  out.max_interrupts_between_frames = s.max_between.load(std::memory_order_relaxed);
  out.last_valid_frame_ns = s.last_valid_frame_ns.load(std::memory_order_relaxed);
  out.last_cut_ns = s.last_cut_ns.load(std::memory_order_relaxed);
  out.last_cut_after_frame_ns = s.last_cut_after_frame_ns.load(std::memory_order_relaxed);
  out.last_resume_ns = s.last_resume_ns.load(std::memory_order_relaxed);
  return out;
}

bool SimulatedMotorController::wait_until(const std::function<bool(const PeerSnapshot&)>& done,
                                          double timeout_s) const {
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::nanoseconds(static_cast<std::int64_t>(timeout_s * 1e9));
  while (std::chrono::steady_clock::now() < end) {
    if (done(snapshot())) return true;
    std::this_thread::sleep_for(std::chrono::microseconds(100));
  }
  return done(snapshot());
}

void SimulatedMotorController::run() noexcept {
  Shared& s = *shared_;
  const double ns_per_interrupt = 1e9 / config_.interrupt_rate_hz;
  const std::int64_t start_ns = monotonic_ns();
  auto interrupts_at = [&](std::int64_t t_ns) {
    return static_cast<std::uint64_t>(static_cast<double>(t_ns - start_ns) / ns_per_interrupt);
  };

  SequenceTracker sequence;
  bool has_valid = false;  // a valid frame since start
  bool zeroed = false;     // deadline cut, not yet resumed
  bool last_rejected = false;
  std::uint32_t good_in_a_row = 0;  // consecutive on-time valid frames while zeroed
  std::uint64_t last_valid_irq = 0;
  std::uint64_t last_frame_irq = 0;  // at the last accepted frame (for the interval word)
  std::uint64_t cuts = 0;
  std::uint16_t echo = 0;
  std::uint16_t between = 0;
  double applied_nm = 0.0;
  bool enabled = false;

  FrameWords reply{};
  std::uint8_t reply_bytes[kFrameBytes];
  std::uint8_t in_bytes[kFrameBytes];
  std::size_t have = 0;

  auto prepare_reply = [&] {
    const sim::SensorFrame f = s.simulator.sense();
    SlaveFrame out;
    out.echoed_sequence = echo;
    out.pedal_torque_nm = f.pedal_torque_nm;
    out.pedal_torque_adc =
        static_cast<std::uint16_t>(std::min<std::uint32_t>(f.torque_adc_counts, 0xFFFFu));
    out.crank_angle_rad = f.crank_angle_rad;
    out.cadence_rad_s = f.cadence_rad_s;
    out.wheel_speed_mps = f.wheel_speed_mps;
    out.applied_motor_torque_nm = applied_nm;
    out.brake = f.brake;
    out.walk = f.walk;
    out.fault = fault_.load(std::memory_order_relaxed);
    out.interrupts_since_last_frame = between;
    out.status = static_cast<std::uint16_t>(
        (zeroed ? slave_status::kTorqueZeroedDeadline : 0u) |
        (!has_valid ? slave_status::kAwaitingMaster : 0u) |
        (last_rejected ? slave_status::kLastFrameRejected : 0u) |
        (enabled ? slave_status::kEnabled : 0u) | ((cuts & 0xFFu) << slave_status::kCutCountShift));
    encode(out, reply);
    to_wire_bytes(reply, reply_bytes);
  };

  auto cut = [&](std::int64_t now_ns) {
    zeroed = true;
    good_in_a_row = 0;
    applied_nm = 0.0;
    ++cuts;
    sequence.reset();
    s.torque_zeroed.store(true, std::memory_order_relaxed);
    s.applied_torque_nm.store(0.0, std::memory_order_relaxed);
    s.last_cut_ns.store(now_ns, std::memory_order_relaxed);
    s.last_cut_after_frame_ns.store(now_ns - s.last_valid_frame_ns.load(std::memory_order_relaxed),
                                    std::memory_order_relaxed);
    s.deadline_cuts.store(cuts, std::memory_order_relaxed);
    prepare_reply();  // the next reply already says so
  };

  auto process_frame = [&](std::int64_t now_ns) {
    // The reply was ready before this frame came in: it goes out first, like SPI.
    if (conn_fd_ >= 0) {
      [[maybe_unused]] const ssize_t n = ::send(conn_fd_, reply_bytes, kFrameBytes, MSG_NOSIGNAL);
    }
    FrameWords words{};
    from_wire_bytes(in_bytes, words);
    MasterFrame frame;
    LinkError error = decode(words, frame);
    if (error == LinkError::None) error = sequence.check(frame.sequence);
    if (error != LinkError::None) {
      errors_.count(error);
      s.frames_rejected.fetch_add(1, std::memory_order_relaxed);
      last_rejected = true;
      if (error == LinkError::BadStartWord) {
        // Out of step on a byte stream: drop what is queued, the master sends whole frames.
        std::uint8_t junk[256];
        while (::read(conn_fd_, junk, sizeof junk) > 0) {
        }
      }
      prepare_reply();
      return;
    }
    const std::uint64_t irq = interrupts_at(now_ns);
    const std::uint64_t since_valid = irq - last_valid_irq;
    if (has_valid && !zeroed && since_valid > config_.deadline_interrupts) {
      cut(now_ns);  // the thread saw the frame late, the interrupt clock would have cut already
    }
    const bool on_time = has_valid && since_valid <= config_.deadline_interrupts;
    between = static_cast<std::uint16_t>(std::min<std::uint64_t>(irq - last_frame_irq, 0xFFFFu));
    s.last_between.store(between, std::memory_order_relaxed);
    if (has_valid && !zeroed && between > s.max_between.load(std::memory_order_relaxed)) {
      s.max_between.store(between, std::memory_order_relaxed);
    }
    last_frame_irq = irq;
    last_valid_irq = irq;
    has_valid = true;
    last_rejected = false;
    sequence.accept(frame.sequence);
    s.awaiting_master.store(false, std::memory_order_relaxed);
    s.last_valid_frame_ns.store(now_ns, std::memory_order_relaxed);
    s.frames_accepted.fetch_add(1, std::memory_order_relaxed);
    s.commanded_torque_nm.store(frame.motor_torque_nm, std::memory_order_relaxed);
    if (zeroed) {
      good_in_a_row = on_time ? good_in_a_row + 1 : 1;
      if (good_in_a_row >= config_.resume_valid_frames) {
        zeroed = false;
        s.torque_zeroed.store(false, std::memory_order_relaxed);
        s.resumes.fetch_add(1, std::memory_order_relaxed);
        s.last_resume_ns.store(now_ns, std::memory_order_relaxed);
      }
    }
    const sim::SensorFrame sensed = s.simulator.sense();
    enabled = frame.enable;
    const bool may_apply = !zeroed && frame.enable && !frame.brake && !sensed.brake &&
                           !fault_.load(std::memory_order_relaxed);
    applied_nm = may_apply ? frame.motor_torque_nm : 0.0;
    s.applied_torque_nm.store(applied_nm, std::memory_order_relaxed);
    s.simulator.step(applied_nm);
    echo = frame.sequence;
    prepare_reply();
  };

  prepare_reply();
  while (!stop_.load(std::memory_order_relaxed)) {
    const std::int64_t now_ns = monotonic_ns();
    const std::uint64_t irq = interrupts_at(now_ns);
    s.interrupts.store(irq, std::memory_order_relaxed);
    if (has_valid && !zeroed && irq - last_valid_irq > config_.deadline_interrupts) cut(now_ns);

    // Sleep until the next deadline crossing (or at most kMaxPollNs) unless bytes come in.
    std::int64_t wait_ns = kMaxPollNs;
    if (has_valid && !zeroed) {
      const auto due_ns =
          start_ns + static_cast<std::int64_t>(std::ceil(
                         static_cast<double>(last_valid_irq + config_.deadline_interrupts + 1) *
                         ns_per_interrupt));
      wait_ns = std::clamp<std::int64_t>(due_ns - now_ns, 0, kMaxPollNs);
    }
    const int fd = conn_fd_ >= 0 ? conn_fd_ : listen_fd_;
    if (fd < 0) {
      const timespec ts{0, static_cast<long>(wait_ns)};
      nanosleep(&ts, nullptr);
      continue;
    }
    pollfd p{fd, POLLIN, 0};
    const timespec ts{0, static_cast<long>(wait_ns)};
    if (ppoll(&p, 1, &ts, nullptr) <= 0) continue;

    if (conn_fd_ < 0) {  // listening: take the next master
      const int c = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (c >= 0) {
        conn_fd_ = c;
        have = 0;
        s.connected.store(true, std::memory_order_relaxed);
      }
      continue;
    }
    for (;;) {
      const ssize_t n = ::read(conn_fd_, in_bytes + have, kFrameBytes - have);
      if (n > 0) {
        have += static_cast<std::size_t>(n);
        if (have == kFrameBytes) {
          process_frame(monotonic_ns());
          have = 0;
        }
        continue;
      }
      if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
        // The master went away: the deadline cuts the torque; a listening peer waits for the
        // next one.
        ::close(conn_fd_);
        conn_fd_ = -1;
        have = 0;
        s.connected.store(false, std::memory_order_relaxed);
      }
      break;
    }
  }
}

StopProbeResult probe_master_stop(SimulatedMotorController& peer, pid_t master, double timeout_s) {
  StopProbeResult r;
  const PeerSnapshot before = peer.snapshot();
  const std::int64_t stop_ns = monotonic_ns();
  ::kill(master, SIGSTOP);
  r.cut = peer.wait_until(
      [&](const PeerSnapshot& s) {
        return s.torque_zeroed && s.deadline_cuts > before.deadline_cuts;
      },
      timeout_s);
  const PeerSnapshot at_cut = peer.snapshot();
  if (r.cut) {
    r.cut_after_stop_s = static_cast<double>(at_cut.last_cut_ns - stop_ns) * 1e-9;
    r.cut_after_last_frame_s = static_cast<double>(at_cut.last_cut_after_frame_ns) * 1e-9;
  }
  const std::int64_t cont_ns = monotonic_ns();
  ::kill(master, SIGCONT);
  r.resumed = peer.wait_until(
      [&](const PeerSnapshot& s) { return !s.torque_zeroed && s.resumes > at_cut.resumes; },
      timeout_s);
  if (r.resumed) {
    r.resume_after_cont_s = static_cast<double>(peer.snapshot().last_resume_ns - cont_ns) * 1e-9;
  }
  return r;
}

}  // namespace ebike::link
