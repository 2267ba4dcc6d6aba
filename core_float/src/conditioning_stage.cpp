#include <algorithm>
#include <cmath>

#include "ebike/float/conditioning/stage.hpp"

namespace ebike::flt {

namespace {
constexpr double kTwoPi = 6.283185307179586476925;
constexpr double kUsPerS = 1e6;
using law::FaultCode;
}  // namespace

bool conditioning_params_valid(const ConditioningParams& p) noexcept {
  if (!law::integer_params_valid(p)) return false;
  for (std::size_t i = 1; i < p.calibration_points; ++i) {
    const double t = p.calibration[i].torque_nm;
    if (!std::isfinite(t) || t <= p.calibration[i - 1].torque_nm) return false;
  }
  const double positives[] = {p.stuck_torque_nm, p.stuck_ripple_nm, p.pas_stop_distance_m,
                              p.wheel_radius_m,  p.max_accel_mps2,  p.wheel_lost_torque_nm};
  for (const double v : positives) {
    if (!std::isfinite(v) || v <= 0.0) return false;
  }
  if (!std::isfinite(p.jump_margin_mps) || p.jump_margin_mps < 0.0) return false;
  if (!std::isfinite(p.limp_scale) || p.limp_scale < 0.0 || p.limp_scale > 1.0) return false;
  if (!std::isfinite(p.max_wheel_per_crank) || p.max_wheel_per_crank <= 0.0 ||
      p.max_wheel_per_crank > 20.0)
    return false;
  return p.calibration[0].torque_nm == 0.0;
}

// ---------------------------------------------------------------- torque

TorqueConditioner::TorqueConditioner(const ConditioningParams& params) noexcept
    : params_(params), zero_config_{params.nominal_zero_counts,  params.zero_min_counts,
                                    params.zero_max_counts,      params.zero_learn_ms,
                                    params.drift_band_counts,    params.drift_quiet_ms,
                                    params.drift_rate_x256_per_s} {}

void TorqueConditioner::rider_reset() noexcept {
  zero_.restart();
  median_.reset();
  have_valid_ = false;
  filtered_nm_ = 0.0;
  flat_turns_ = 0;
  turn_started_ = false;
  no_cadence_.reset();
}

double TorqueConditioner::calibrate(std::int32_t above_zero_x256, bool& saturated) const noexcept {
  const auto& table = params_.calibration;
  const std::size_t n = params_.calibration_points;
  saturated = false;
  if (above_zero_x256 <= 0) return 0.0;
  for (std::size_t i = 1; i < n; ++i) {
    const std::int32_t hi_x256 = table[i].counts_above_zero * 256;
    if (above_zero_x256 < hi_x256) {
      const std::int32_t lo_x256 = table[i - 1].counts_above_zero * 256;
      const double frac =
          static_cast<double>(above_zero_x256 - lo_x256) / static_cast<double>(hi_x256 - lo_x256);
      return table[i - 1].torque_nm + (table[i].torque_nm - table[i - 1].torque_nm) * frac;
    }
  }
  saturated = above_zero_x256 > table[n - 1].counts_above_zero * 256;
  return table[n - 1].torque_nm;
}

double TorqueConditioner::step(std::uint16_t counts, std::uint32_t dt_us, const CrankState& crank,
                               law::FaultBook& book) noexcept {
  const ConditioningParams& p = params_;
  // 1. Electrical window. Until a fault is confirmed an out-of-window sample is replaced by
  //    the last valid one: a broken wire never reaches the law as a torque step.
  const bool low = counts < p.open_below_counts;
  const bool high = counts > p.short_above_counts;
  book.set(FaultCode::kTorqueOpen,
           open_.update(low, dt_us, p.electrical_set_ms, p.electrical_clear_ms));
  book.set(FaultCode::kTorqueShort,
           short_.update(high, dt_us, p.electrical_set_ms, p.electrical_clear_ms));
  if (!low && !high) {
    last_valid_counts_ = counts;
    have_valid_ = true;
  }
  const bool electrical_fault =
      book.active(FaultCode::kTorqueOpen) || book.active(FaultCode::kTorqueShort);
  if (!have_valid_ || electrical_fault) {
    filtered_nm_ = 0.0;
    median_.reset();
    turn_started_ = false;
    flat_turns_ = 0;
    no_cadence_.reset();
    book.set(FaultCode::kTorqueCalibrating, zero_.calibrating());
    return 0.0;
  }
  // 2. One-sample spikes.
  const std::int32_t c = median_.step(last_valid_counts_);
  // 3. Zero.
  zero_.update(c, dt_us, zero_config_);
  book.set(FaultCode::kTorqueCalibrating, zero_.calibrating());
  book.set(FaultCode::kTorqueOffsetDeferred, zero_.deferred());
  book.set(FaultCode::kTorqueOffsetImplausible,
           zero_.state() == law::ZeroTracker::State::kImplausible);
  if (zero_.calibrating()) {
    filtered_nm_ = 0.0;
    return 0.0;
  }
  // 4. Calibration table.
  bool saturated = false;
  const double torque_nm = calibrate(c * 256 - zero_.zero_x256(), saturated);
  book.set(FaultCode::kTorqueSaturated, saturated_.update(saturated, dt_us, 0, p.info_clear_ms));
  // 5. First-order low-pass, α = dt / (τ + dt) (exact for any dt, no division by zero).
  const double alpha = static_cast<double>(dt_us) / static_cast<double>(p.filter_tau_us + dt_us);
  filtered_nm_ += alpha * (torque_nm - filtered_nm_);
  // 6. Torque without crank motion (stuck-high sensor or lost PAS; VESC PR 726).
  // "Pushing": above the threshold at some moment of the last second (a pedalling rider's
  // torque dips at each dead centre; a resting foot or a stuck sensor stays above).
  if (filtered_nm_ > p.stuck_torque_nm)
    since_push_us_ = 0;
  else if (since_push_us_ < 1000000u)
    since_push_us_ += dt_us;
  const bool pushing = since_push_us_ < 1000000u;
  if (crank.trusted) {
    book.set(FaultCode::kTorqueWithoutCadence, false);
    no_cadence_.reset();
  } else if (no_cadence_.update(pushing, dt_us, p.no_cadence_ms)) {
    book.set(FaultCode::kTorqueWithoutCadence, true);
  }
  // 7. Stuck sensor while pedalling: a rider's torque rises and falls twice per turn; a flat
  //    reading over whole turns is a sensor frozen at a value.
  // A short loss of trust (a slow stroke timing out) restarts the turn, not the count.
  if (!crank.trusted) {
    turn_started_ = false;
  } else {
    if (!turn_started_) {
      turn_min_nm_ = filtered_nm_;
      turn_max_nm_ = filtered_nm_;
      turn_started_ = true;
    }
    turn_min_nm_ = std::min(turn_min_nm_, filtered_nm_);
    turn_max_nm_ = std::max(turn_max_nm_, filtered_nm_);
    if (crank.turn_completed) {
      const bool flat =
          turn_max_nm_ > p.stuck_torque_nm && turn_max_nm_ - turn_min_nm_ < p.stuck_ripple_nm;
      flat_turns_ =
          flat ? static_cast<std::uint8_t>(std::min(flat_turns_ + 1, 255)) : std::uint8_t{0};
      if (flat_turns_ >= p.stuck_turns) book.set(FaultCode::kTorqueStuck, true);
      turn_min_nm_ = filtered_nm_;
      turn_max_nm_ = filtered_nm_;
    }
  }
  return std::max(filtered_nm_, 0.0);
}

// ---------------------------------------------------------------- cadence

CadenceConditioner::CadenceConditioner(const ConditioningParams& params) noexcept
    : params_(params), config_{params.pas_edges_per_rev, params.pas_trust_edges,
                               params.pas_rate_edges,    params.pas_stop_period_factor,
                               params.pas_stop_floor_ms, params.pas_stop_max_ms} {}

std::uint32_t CadenceConditioner::speed_cap_us(double wheel_speed_mps) const noexcept {
  const double cap_s = static_cast<double>(params_.pas_stop_max_ms) * 1e-3;
  if (!(wheel_speed_mps > 0.0)) return params_.pas_stop_max_ms * 1000u;
  const double t_s = std::min(cap_s, params_.pas_stop_distance_m / wheel_speed_mps);
  return static_cast<std::uint32_t>(t_s * kUsPerS);
}

void CadenceConditioner::step(std::int32_t edge_count, std::uint32_t dt_us, double wheel_speed_mps,
                              law::FaultBook& book) noexcept {
  pas_.update(edge_count, dt_us, speed_cap_us(std::fabs(wheel_speed_mps)), config_);
  book.set(FaultCode::kCadenceVibration,
           vibration_.update(pas_.vibration_event(), dt_us, 0, params_.vibration_clear_ms));
  book.set(FaultCode::kBackpedal,
           backpedal_.update(pas_.backward(), dt_us, 0, params_.info_clear_ms));
  cadence_rad_s_ = 0.0;
  if (!pas_.trusted(config_)) return;
  const law::EdgeTracker::Span s = pas_.span(config_);
  if (s.edges == 0) return;
  const double edge_rad = kTwoPi / static_cast<double>(params_.pas_edges_per_rev);
  // An edge overdue by more than the last period: the crank is at least this slow now.
  const bool overdue = std::uint64_t{pas_.since_edge_us()} * s.edges > s.time_us;
  cadence_rad_s_ =
      overdue ? edge_rad * kUsPerS / static_cast<double>(pas_.since_edge_us())
              : edge_rad * static_cast<double>(s.edges) * kUsPerS / static_cast<double>(s.time_us);
}

double CadenceConditioner::crank_angle_rad() const noexcept {
  const std::int64_t epr = params_.pas_edges_per_rev;
  std::int64_t cell = pas_.net_edges() % epr;
  if (cell < 0) cell += epr;
  double angle = static_cast<double>(cell) * kTwoPi / static_cast<double>(epr);
  if (params_.crank_interpolate && pas_.trusted(config_)) {
    // Ho eq (18) on the crank: θ = θ_edge + ω̂·(t − t_edge), ω̂ = edges / time over the last
    // rate window, bounded below the next edge (a late edge must not be anticipated).
    const law::EdgeTracker::Span s = pas_.span(config_);
    if (s.edges != 0) {
      const double frac =
          std::min(static_cast<double>(pas_.since_edge_us()) * static_cast<double>(s.edges) /
                       static_cast<double>(s.time_us),
                   1.0);
      angle += frac * kTwoPi / static_cast<double>(epr);
      if (angle >= kTwoPi) angle -= kTwoPi;
    }
  }
  return angle;
}

// ---------------------------------------------------------------- wheel

WheelSpeedConditioner::WheelSpeedConditioner(const ConditioningParams& params) noexcept
    : params_(params), circumference_m_(kTwoPi * params.wheel_radius_m) {}

double WheelSpeedConditioner::rate_mps(std::uint32_t edges, std::uint32_t time_us) const noexcept {
  return circumference_m_ * static_cast<double>(edges) * kUsPerS /
         (static_cast<double>(params_.wheel_edges_per_rev) * static_cast<double>(time_us));
}

void WheelSpeedConditioner::step(const law::RawSensorInput& raw, law::FaultBook& book) noexcept {
  const ConditioningParams& p = params_;
  now_us_ += raw.dt_us;
  const law::WheelEdgeDecoder::Result e =
      decoder_.update(p.wheel_source, raw.hall_sector, raw.encoder_count);
  book.set(FaultCode::kHallInvalid,
           hall_invalid_.update(e.invalid, raw.dt_us, p.hall_invalid_set_ms, p.wheel_clear_ms));
  tracker_.update(e.delta, now_us_);
  bool implausible = e.skipped;

  const law::EdgeTracker::Span s = tracker_.span(p.wheel_rate_edges);
  const std::uint32_t since_us = tracker_.any() ? now_us_ - tracker_.last_edge_us() : 0xFFFFFFFFu;
  std::uint64_t stop_us = std::uint64_t{p.wheel_stop_max_ms} * 1000u;
  if (s.edges != 0) {
    stop_us = std::min(stop_us, std::uint64_t{s.time_us} * p.wheel_stop_period_factor / s.edges);
  }
  const double sign = tracker_.direction() < 0 ? -1.0 : 1.0;
  if (!tracker_.any() || since_us > stop_us) {
    tracker_.restart();
    speed_mps_ = 0.0;
    fresh_ = true;
    rejects_ = 0;
  } else if (e.delta != 0) {
    if (s.edges != 0) {
      const double proposed = sign * rate_mps(s.edges, s.time_us);
      // Plausible change since the last evaluation: max_accel × elapsed + margin.
      const double allowed =
          p.max_accel_mps2 * static_cast<double>(now_us_ - last_eval_us_) / kUsPerS +
          p.jump_margin_mps + std::fabs(speed_mps_) * 0.125;
      if (fresh_ || std::fabs(proposed - speed_mps_) <= allowed) {
        speed_mps_ = proposed;
        rejects_ = 0;
        fresh_ = false;
      } else {
        implausible = true;
        ++rejected_total_;
        if (++rejects_ >= p.jump_accept_after) {  // consistent: the wheel really did change
          speed_mps_ = proposed;
          rejects_ = 0;
        }
      }
      last_eval_us_ = now_us_;
    }
  } else if (s.edges != 0 && std::uint64_t{since_us} * s.edges > s.time_us) {
    // Overdue edge: the wheel is at most this fast (decays as 1/t until the stop timeout).
    const double bound = rate_mps(1, since_us);
    if (std::fabs(speed_mps_) > bound) speed_mps_ = sign * bound;
    last_eval_us_ = now_us_;
  }
  book.set(FaultCode::kWheelImplausible,
           implausible_.update(implausible, raw.dt_us, 0, p.info_clear_ms));
}

void WheelSpeedConditioner::check_loss(double pedal_torque_nm, bool cadence_trusted,
                                       std::uint32_t dt_us, law::FaultBook& book) noexcept {
  const ConditioningParams& p = params_;
  const bool no_signal = speed_mps_ == 0.0;
  // "Pushing": above the threshold at some moment of the last second (a rider's torque dips
  // at each dead centre, so the instantaneous value would restart the timer twice a turn).
  if (pedal_torque_nm >= p.wheel_lost_torque_nm)
    since_push_us_ = 0;
  else if (since_push_us_ < 1000000u)
    since_push_us_ += dt_us;
  if (lost_set_.update(no_signal && cadence_trusted && since_push_us_ < 1000000u, dt_us,
                       p.wheel_lost_ms)) {
    book.set(FaultCode::kWheelSpeedLost, true);
  }
  if (lost_clear_.update(!no_signal, dt_us, p.wheel_clear_ms))
    book.set(FaultCode::kWheelSpeedLost, false);
}

// ---------------------------------------------------------------- stage

ConditioningStage::ConditioningStage(const ConditioningParams& params) noexcept
    : params_(params),
      config_ok_(conditioning_params_valid(params)),
      torque_(params),
      cadence_(params),
      wheel_(params) {
  book_.set(FaultCode::kBadConfig, !config_ok_);
}

void ConditioningStage::rider_reset() noexcept {
  book_.rider_reset();
  torque_.rider_reset();
  cadence_.rider_reset();
  book_.set(FaultCode::kBadConfig, !config_ok_);
}

ConditioningStage::Output ConditioningStage::step(const law::RawSensorInput& raw) noexcept {
  Output out;
  if (!config_ok_) {
    out.faults = book_.bits();
    out.input.dt_s = static_cast<double>(raw.dt_us) / kUsPerS;
    out.input.brake = raw.brake;
    return out;
  }
  wheel_.step(raw, book_);
  cadence_.step(raw.pas_edge_count, raw.dt_us, wheel_.speed_mps(), book_);
  const CrankState crank = cadence_.crank();
  const double torque_nm = torque_.step(raw.torque_adc_counts, raw.dt_us, crank, book_);
  wheel_.check_loss(torque_nm, crank.trusted, raw.dt_us, book_);

  law::AssistInput<Numerics>& in = out.input;
  in.pedal_torque_nm = torque_nm;
  in.crank_angle = cadence_.crank_angle_rad();
  if (params_.crank_abs_counts_per_rev != 0) {
    // Absolute crank sensor: its count from TDC, [0, cpr), one count of resolution.
    const std::int32_t cpr = params_.crank_abs_counts_per_rev;
    std::int32_t c = (static_cast<std::int32_t>(raw.crank_abs_counts) -
                      static_cast<std::int32_t>(params_.crank_abs_zero_counts)) %
                     cpr;
    if (c < 0) c += cpr;
    in.crank_angle = static_cast<double>(c) * kTwoPi / static_cast<double>(cpr);
  }
  in.cadence_rad_s = cadence_.cadence_rad_s();
  in.wheel_speed_mps = wheel_.speed_mps();
  in.dt_s = static_cast<double>(raw.dt_us) / kUsPerS;
  in.assist_level = std::min(raw.assist_level, law::kMaxAssistLevel);
  in.brake = raw.brake;
  in.walk = raw.walk;
  out.faults = book_.bits();
  out.cadence_trusted = crank.trusted;
  out.zero_x256 = torque_.zero().zero_x256();
  out.crank_edges = cadence_.tracker().net_edges();
  // Limp speed bound: the wheel speed is unknown while its fault is active, or while the wheel
  // reads zero with the crank turning forward (the 2 s before wheel_speed_lost confirms; at
  // 24 km/h the Hall stop timeout zeroes the reading within ~11 ms). A trusted forward cadence
  // means the chain is engaged: v ≤ cadence × max_wheel_per_crank × wheel_radius, the larger
  // of that and any reading goes to the limiter (a higher speed only ever fades more). With
  // the speed fault active and no trusted cadence nothing bounds the speed (walk assist, the
  // torque start): zero assist.
  const bool speed_fault =
      book_.active(FaultCode::kWheelSpeedLost) || book_.active(FaultCode::kHallInvalid);
  bool zero = book_.zero_assist();
  if (crank.trusted && (speed_fault || in.wheel_speed_mps == 0.0)) {
    const double bound = in.cadence_rad_s * params_.max_wheel_per_crank * params_.wheel_radius_m;
    in.wheel_speed_mps = std::max(std::fabs(in.wheel_speed_mps), bound);
    out.speed_bounded = true;
  } else if (speed_fault) {
    zero = true;
  }
  if (zero) {
    out.assist_scale = 0.0;
    in.pedal_torque_nm = 0.0;
    in.cadence_rad_s = 0.0;
  } else {
    out.assist_scale = book_.reduced_assist() ? params_.limp_scale : 1.0;
  }
  return out;
}

}  // namespace ebike::flt
