#include "ebike/link/link_backend.hpp"

#include <cmath>
#include <cstdio>
#include <ctime>

#include <unistd.h>

#include "ebike/link/stream_transport.hpp"

namespace ebike::link {
namespace {

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

constexpr double kMaxCommandNm = 32767.0 * kMotorTorqueLsbNm;
constexpr double kMinCommandNm = -32768.0 * kMotorTorqueLsbNm;

}  // namespace

LinkBackend::LinkBackend(std::unique_ptr<Transport> transport, const LinkConfig& config)
    : transport_(std::move(transport)), config_(config), open_ns_(monotonic_ns()) {}

void LinkBackend::fail(assistd::BackendFrame& frame, LinkError error) noexcept {
  errors_.count(error);
  frame.valid = false;
  last_valid_.store(false, std::memory_order_relaxed);
}

void LinkBackend::read(assistd::BackendFrame& frame) noexcept {
  ++sequence_;
  const MasterFrame command{sequence_, command_nm_, enabled_, brake_};
  encode(command, tx_);
  echo_.sending(sequence_);
  const std::int64_t t0_ns = monotonic_ns();
  const bool sent = transport_->transfer(tx_, rx_);
  const std::int64_t t1_ns = monotonic_ns();
  const std::int64_t took_ns = t1_ns - t0_ns;
  exchanges_.fetch_add(1, std::memory_order_relaxed);
  last_exchange_ns_.store(took_ns, std::memory_order_relaxed);
  if (took_ns > max_exchange_ns_.load(std::memory_order_relaxed)) {
    max_exchange_ns_.store(took_ns, std::memory_order_relaxed);  // one writer: no CAS needed
  }
  frame.time_us = static_cast<std::uint64_t>((t1_ns - open_ns_) / 1000);
  if (!sent) {
    fail(frame, transport_->last_error());
    return;
  }
  SlaveFrame reply;
  LinkError error = decode(rx_, reply);
  if (error == LinkError::None) error = echo_.check(reply.echoed_sequence);
  if (error != LinkError::None) {
    fail(frame, error);
    return;
  }
  echo_.accept(reply.echoed_sequence);
  frame.pedal_torque_nm = reply.pedal_torque_nm;
  frame.crank_angle_rad = reply.crank_angle_rad;
  frame.cadence_rad_s = reply.cadence_rad_s;
  frame.wheel_speed_mps = reply.wheel_speed_mps;
  frame.brake = reply.brake;
  frame.walk = reply.walk;
  frame.valid = true;
  brake_ = reply.brake;
  valid_frames_.fetch_add(1, std::memory_order_relaxed);
  last_valid_.store(true, std::memory_order_relaxed);
  peer_status_.store(reply.status, std::memory_order_relaxed);
  peer_fault_.store(reply.fault, std::memory_order_relaxed);
  peer_applied_torque_nm_.store(reply.applied_motor_torque_nm, std::memory_order_relaxed);
}

void LinkBackend::write(double motor_torque_nm) noexcept {
  if (std::isnan(motor_torque_nm)) motor_torque_nm = 0.0;
  command_nm_ = std::fmin(std::fmax(motor_torque_nm, kMinCommandNm), kMaxCommandNm);
  enabled_ = true;
}

LinkStats LinkBackend::stats() const noexcept {
  LinkStats s;
  s.exchanges = exchanges_.load(std::memory_order_relaxed);
  s.valid_frames = valid_frames_.load(std::memory_order_relaxed);
  for (std::size_t i = 0; i < kLinkErrorKinds; ++i) {
    s.errors[i] = errors_.of(static_cast<LinkError>(i));
  }
  s.error_total = errors_.total();
  s.last_exchange_ns = last_exchange_ns_.load(std::memory_order_relaxed);
  s.max_exchange_ns = max_exchange_ns_.load(std::memory_order_relaxed);
  s.last_valid = last_valid_.load(std::memory_order_relaxed);
  s.peer_status = peer_status_.load(std::memory_order_relaxed);
  s.peer_fault = peer_fault_.load(std::memory_order_relaxed);
  s.peer_applied_torque_nm = peer_applied_torque_nm_.load(std::memory_order_relaxed);
  return s;
}

assistd::BackendStatus LinkBackend::status() const {
  const LinkStats s = stats();
  const bool zeroed = (s.peer_status & slave_status::kTorqueZeroedDeadline) != 0;
  assistd::BackendStatus out;
  out.ok = s.last_valid && !zeroed && !s.peer_fault;
  out.errors = s.error_total;
  std::string text = std::string("link over ") + transport_->name() + ": " +
                     std::to_string(s.exchanges) + " exchanges, " + std::to_string(s.valid_frames) +
                     " valid; errors";
  for (std::size_t i = 1; i < kLinkErrorKinds; ++i) {
    text +=
        std::string(" ") + to_string(static_cast<LinkError>(i)) + "=" + std::to_string(s.errors[i]);
  }
  char peer[160];
  std::snprintf(peer, sizeof peer,
                "; exchange last %.0f us max %.0f us; peer %s%s%s, applying %.3f N·m, "
                "deadline cuts %u (mod 256)",
                static_cast<double>(s.last_exchange_ns) * 1e-3,
                static_cast<double>(s.max_exchange_ns) * 1e-3,
                zeroed ? "TORQUE ZEROED (master missed real time)" : "applying commands",
                s.peer_fault ? ", FAULT" : "",
                (s.peer_status & slave_status::kAwaitingMaster) != 0 ? ", awaiting master" : "",
                s.peer_applied_torque_nm,
                static_cast<unsigned>(s.peer_status >> slave_status::kCutCountShift));
  text += peer;
  out.description = std::move(text);
  return out;
}

std::unique_ptr<assistd::Backend> make_link_backend(const LinkConfig& config, std::string& error) {
  if (!(config.period_s > 0.0) || !(config.reply_timeout_fraction > 0.0) ||
      config.reply_timeout_fraction > 1.0) {
    error = "link: period_s must be > 0 and reply_timeout_fraction in (0, 1]";
    if (config.transport == LinkTransportKind::Fd && config.fd >= 0) ::close(config.fd);
    return nullptr;
  }
  const auto timeout_ns = static_cast<std::int64_t>(
      std::llround(config.period_s * config.reply_timeout_fraction * 1e9));
  std::unique_ptr<Transport> transport;
  switch (config.transport) {
    case LinkTransportKind::Spidev: {
      auto spi = std::make_unique<SpidevTransport>();
      if (!spi->open(config.spidev, error)) return nullptr;
      transport = std::move(spi);
      break;
    }
    case LinkTransportKind::UnixSocket: {
      const int fd = StreamTransport::connect_unix(config.socket_path, error);
      if (fd < 0) return nullptr;
      transport = std::make_unique<StreamTransport>(fd, timeout_ns);
      break;
    }
    case LinkTransportKind::Fd:
      if (config.fd < 0) {
        error = "link: transport Fd needs a connected fd (got " + std::to_string(config.fd) + ")";
        return nullptr;
      }
      transport = std::make_unique<StreamTransport>(config.fd, timeout_ns);
      break;
  }
  return std::make_unique<LinkBackend>(std::move(transport), config);
}

}  // namespace ebike::link
