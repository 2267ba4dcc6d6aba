#include "ebike/fixed/conditioning/stage.hpp"

namespace ebike::fixed {

namespace {
using law::FaultCode;
constexpr std::int64_t kUsPerS = 1000000;
// 2π in Q3_28 (1.4e-9 relative): the numerator of every angular rate.
constexpr Q<3, 28> kTwoPi{6.283185307179586476925L};

// n / d rounded to nearest, ties away from zero; d > 0.
constexpr std::int64_t round_div(std::int64_t n, std::int64_t d) noexcept {
  return n >= 0 ? (n + d / 2) / d : -((-n + d / 2) / d);
}
constexpr std::uint64_t umin(std::uint64_t a, std::uint64_t b) noexcept { return a < b ? a : b; }
}  // namespace

bool conditioning_params_valid(const ConditioningParams& p) noexcept {
  if (!law::integer_params_valid(p)) return false;
  for (std::size_t i = 1; i < p.calibration_points; ++i) {
    if (!(p.calibration[i - 1].torque_nm < p.calibration[i].torque_nm)) return false;
  }
  const Q8_23 positives[] = {p.stuck_torque_nm, p.stuck_ripple_nm, p.max_accel_mps2,
                             p.wheel_lost_torque_nm};
  for (const Q8_23 v : positives) {
    if (!(Q8_23::zero() < v)) return false;
  }
  if (!(Q16_15::zero() < p.pas_stop_distance_m) || !(Q16_15::zero() < p.wheel_radius_m))
    return false;
  if (p.jump_margin_mps < Q8_23::zero()) return false;
  if (p.limp_scale < Q8_23::zero() || Q8_23::one() < p.limp_scale) return false;
  if (!(Q8_23::zero() < p.max_wheel_per_crank) ||
      Q8_23::from_raw(std::int32_t{20} << 23) < p.max_wheel_per_crank)
    return false;
  return p.calibration[0].torque_nm == Q8_23::zero();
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
  filtered_nm_ = Q8_23::zero();
  flat_turns_ = 0;
  turn_started_ = false;
  no_cadence_.reset();
}

Q8_23 TorqueConditioner::calibrate(std::int32_t above_zero_x256, bool& saturated) const noexcept {
  const auto& table = params_.calibration;
  const std::size_t n = params_.calibration_points;
  saturated = false;
  if (above_zero_x256 <= 0) return Q8_23::zero();
  for (std::size_t i = 1; i < n; ++i) {
    const std::int32_t hi_x256 = table[i].counts_above_zero * 256;
    if (above_zero_x256 < hi_x256) {
      const std::int32_t lo_x256 = table[i - 1].counts_above_zero * 256;
      // Fraction of the segment in Q1_30: (d − lo) / (hi − lo) ∈ [0, 1), ≤ 0.5 LSB.
      const Q1_30 frac = Q1_30::from_raw(round_div(std::int64_t{above_zero_x256 - lo_x256} << 30,
                                                   std::int64_t{hi_x256 - lo_x256}));
      return table[i - 1].torque_nm + mul<Q8_23>(table[i].torque_nm - table[i - 1].torque_nm, frac);
    }
  }
  saturated = above_zero_x256 > table[n - 1].counts_above_zero * 256;
  return table[n - 1].torque_nm;
}

Q8_23 TorqueConditioner::step(std::uint16_t counts, std::uint32_t dt_us, const CrankState& crank,
                              law::FaultBook& book) noexcept {
  const ConditioningParams& p = params_;
  // 1. Electrical window; out-of-window samples are held until the fault is confirmed.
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
    filtered_nm_ = Q8_23::zero();
    median_.reset();
    turn_started_ = false;
    flat_turns_ = 0;
    no_cadence_.reset();
    book.set(FaultCode::kTorqueCalibrating, zero_.calibrating());
    return Q8_23::zero();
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
    filtered_nm_ = Q8_23::zero();
    return Q8_23::zero();
  }
  // 4. Calibration table.
  bool saturated = false;
  const Q8_23 torque_nm = calibrate(c * 256 - zero_.zero_x256(), saturated);
  book.set(FaultCode::kTorqueSaturated, saturated_.update(saturated, dt_us, 0, p.info_clear_ms));
  // 5. First-order low-pass, α = dt / (τ + dt) in Q1_30.
  const Q1_30 alpha = Q1_30::from_raw(
      round_div(std::int64_t{dt_us} << 30, std::int64_t{p.filter_tau_us} + std::int64_t{dt_us}));
  filtered_nm_ += mul<Q8_23>(alpha, torque_nm - filtered_nm_);
  // 6. Torque without crank motion.
  // "Pushing": above the threshold at some moment of the last second.
  if (p.stuck_torque_nm < filtered_nm_)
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
  // 7. Stuck sensor while pedalling.
  // A short loss of trust (a slow stroke timing out) restarts the turn, not the count.
  if (!crank.trusted) {
    turn_started_ = false;
  } else {
    if (!turn_started_) {
      turn_min_nm_ = filtered_nm_;
      turn_max_nm_ = filtered_nm_;
      turn_started_ = true;
    }
    turn_min_nm_ = min(turn_min_nm_, filtered_nm_);
    turn_max_nm_ = max(turn_max_nm_, filtered_nm_);
    if (crank.turn_completed) {
      const bool flat =
          p.stuck_torque_nm < turn_max_nm_ && turn_max_nm_ - turn_min_nm_ < p.stuck_ripple_nm;
      flat_turns_ = flat ? static_cast<std::uint8_t>(flat_turns_ < 255 ? flat_turns_ + 1 : 255)
                         : std::uint8_t{0};
      if (flat_turns_ >= p.stuck_turns) book.set(FaultCode::kTorqueStuck, true);
      turn_min_nm_ = filtered_nm_;
      turn_max_nm_ = filtered_nm_;
    }
  }
  return max(filtered_nm_, Q8_23::zero());
}

// ---------------------------------------------------------------- cadence

CadenceConditioner::CadenceConditioner(const ConditioningParams& params) noexcept
    : params_(params), config_{params.pas_edges_per_rev, params.pas_trust_edges,
                               params.pas_rate_edges,    params.pas_stop_period_factor,
                               params.pas_stop_floor_ms, params.pas_stop_max_ms} {}

std::uint32_t CadenceConditioner::speed_cap_us(Q8_23 wheel_speed_mps) const noexcept {
  const std::uint64_t cap_us = std::uint64_t{params_.pas_stop_max_ms} * 1000u;
  if (!(Q8_23::zero() < wheel_speed_mps)) return static_cast<std::uint32_t>(cap_us);
  // t = d / v: d in Q16_15, v in Q8_23 → t_us = D · 2^8 · 10^6 / V (truncated, as the float).
  const auto d = static_cast<std::uint64_t>(params_.pas_stop_distance_m.raw());
  const auto v = static_cast<std::uint64_t>(wheel_speed_mps.raw());
  return static_cast<std::uint32_t>(umin(cap_us, (d << 8) * 1000000u / v));
}

void CadenceConditioner::step(std::int32_t edge_count, std::uint32_t dt_us, Q8_23 wheel_speed_mps,
                              law::FaultBook& book) noexcept {
  pas_.update(edge_count, dt_us, speed_cap_us(abs(wheel_speed_mps)), config_);
  book.set(FaultCode::kCadenceVibration,
           vibration_.update(pas_.vibration_event(), dt_us, 0, params_.vibration_clear_ms));
  book.set(FaultCode::kBackpedal,
           backpedal_.update(pas_.backward(), dt_us, 0, params_.info_clear_ms));
  cadence_rad_s_ = Q8_23::zero();
  if (!pas_.trusted(config_)) return;
  const law::EdgeTracker::Span s = pas_.span(config_);
  if (s.edges == 0) return;
  const bool overdue = std::uint64_t{pas_.since_edge_us()} * s.edges > s.time_us;
  const std::uint64_t edges = overdue ? 1u : (s.edges < 4096u ? s.edges : 4096u);
  const std::uint64_t time_us = overdue ? pas_.since_edge_us() : s.time_us;
  // ω = 2π · edges / (epr · t): Q8_23 raw = 2π_Q28 · edges · 10^6 / (epr · t_us · 2^5).
  const auto num =
      static_cast<std::int64_t>(static_cast<std::uint64_t>(kTwoPi.raw()) * edges * 1000000u);
  const auto den =
      static_cast<std::int64_t>(std::uint64_t{params_.pas_edges_per_rev} * time_us * 32u);
  cadence_rad_s_ = Q8_23::from_raw(round_div(num, den));
}

BinaryAngle CadenceConditioner::crank_angle() const noexcept {
  const std::int64_t epr = params_.pas_edges_per_rev;
  std::int64_t cell = pas_.net_edges() % epr;
  if (cell < 0) cell += epr;
  // cell / epr of a turn, rounded to the nearest count of 2^-32 turn.
  auto raw = static_cast<std::uint64_t>(round_div(cell << 32, epr));
  if (params_.crank_interpolate && pas_.trusted(config_)) {
    // Float twin: θ_edge + min(since · edges / time, 1) of one edge. The fraction is formed
    // only below one edge period (since · edges < time_us < 2^32), so the shift by 32 stays
    // below 2^64 / 2 whatever the span's edge count.
    const law::EdgeTracker::Span s = pas_.span(config_);
    if (s.edges != 0) {
      const std::int64_t edge_units = round_div(std::int64_t{1} << 32, epr);
      const std::uint64_t since_edges = std::uint64_t{pas_.since_edge_us()} * s.edges;
      std::int64_t add = edge_units;
      if (since_edges < s.time_us) {
        const std::int64_t num = static_cast<std::int64_t>(since_edges) << 32;
        const std::int64_t den = static_cast<std::int64_t>(s.time_us) * epr;
        add = round_div(num, den);
        add = add < edge_units ? add : edge_units;
      }
      raw += static_cast<std::uint64_t>(add);
    }
  }
  return BinaryAngle::from_raw(static_cast<std::uint32_t>(raw & 0xFFFFFFFFu));
}

// ---------------------------------------------------------------- wheel

WheelSpeedConditioner::WheelSpeedConditioner(const ConditioningParams& params) noexcept
    : params_(params), circumference_m_(mul<Q8_23>(kTwoPi, params.wheel_radius_m)) {}

Q8_23 WheelSpeedConditioner::rate_mps(std::uint32_t edges, std::uint32_t time_us) const noexcept {
  // v = C · edges / (epr · t): Q8_23 raw = C_raw · edges · 10^6 / (epr · t_us).
  const std::uint64_t e = edges < 4096u ? edges : 4096u;
  const auto num =
      static_cast<std::int64_t>(static_cast<std::uint64_t>(circumference_m_.raw()) * e * 1000000u);
  const auto den = static_cast<std::int64_t>(std::uint64_t{params_.wheel_edges_per_rev} * time_us);
  return Q8_23::from_raw(round_div(num, den));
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
    stop_us = umin(stop_us, std::uint64_t{s.time_us} * p.wheel_stop_period_factor / s.edges);
  }
  const bool backward = tracker_.direction() < 0;
  if (!tracker_.any() || since_us > stop_us) {
    tracker_.restart();
    speed_mps_ = Q8_23::zero();
    fresh_ = true;
    rejects_ = 0;
  } else if (e.delta != 0) {
    if (s.edges != 0) {
      const Q8_23 magnitude = rate_mps(s.edges, s.time_us);
      const Q8_23 proposed = backward ? -magnitude : magnitude;
      const std::uint64_t elapsed_us = umin(now_us_ - last_eval_us_, 100000000u);
      const Q8_23 allowed = Q8_23::from_raw(round_div(std::int64_t{p.max_accel_mps2.raw()} *
                                                          static_cast<std::int64_t>(elapsed_us),
                                                      kUsPerS)) +
                            p.jump_margin_mps + Q8_23::from_raw(abs(speed_mps_).raw() / 8);
      if (fresh_ || !(allowed < abs(proposed - speed_mps_))) {
        speed_mps_ = proposed;
        rejects_ = 0;
        fresh_ = false;
      } else {
        implausible = true;
        ++rejected_total_;
        if (++rejects_ >= p.jump_accept_after) {
          speed_mps_ = proposed;
          rejects_ = 0;
        }
      }
      last_eval_us_ = now_us_;
    }
  } else if (s.edges != 0 && std::uint64_t{since_us} * s.edges > s.time_us) {
    const Q8_23 bound = rate_mps(1, since_us);
    if (bound < abs(speed_mps_)) speed_mps_ = backward ? -bound : bound;
    last_eval_us_ = now_us_;
  }
  book.set(FaultCode::kWheelImplausible,
           implausible_.update(implausible, raw.dt_us, 0, p.info_clear_ms));
}

void WheelSpeedConditioner::check_loss(Q8_23 pedal_torque_nm, bool cadence_trusted,
                                       std::uint32_t dt_us, law::FaultBook& book) noexcept {
  const ConditioningParams& p = params_;
  const bool no_signal = speed_mps_ == Q8_23::zero();
  // "Pushing": above the threshold at some moment of the last second.
  if (!(pedal_torque_nm < p.wheel_lost_torque_nm))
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

namespace {
// dt in Q0_31 seconds: dt_us · 2^31 / 10^6, rounded, saturated below 1 s.
Q0_31 dt_seconds(std::uint32_t dt_us) noexcept {
  return Q0_31::from_raw(round_div(std::int64_t{dt_us} << 31, kUsPerS));
}
}  // namespace

ConditioningStage::Output ConditioningStage::step(const law::RawSensorInput& raw) noexcept {
  Output out;
  if (!config_ok_) {
    out.faults = book_.bits();
    out.input.dt_s = dt_seconds(raw.dt_us);
    out.input.brake = raw.brake;
    return out;
  }
  wheel_.step(raw, book_);
  cadence_.step(raw.pas_edge_count, raw.dt_us, wheel_.speed_mps(), book_);
  const CrankState crank = cadence_.crank();
  const Q8_23 torque_nm = torque_.step(raw.torque_adc_counts, raw.dt_us, crank, book_);
  wheel_.check_loss(torque_nm, crank.trusted, raw.dt_us, book_);

  law::AssistInput<Numerics>& in = out.input;
  in.pedal_torque_nm = torque_nm;
  in.crank_angle = cadence_.crank_angle();
  if (params_.crank_abs_counts_per_rev != 0) {
    const std::int64_t cpr = params_.crank_abs_counts_per_rev;
    std::int64_t c = (std::int64_t{raw.crank_abs_counts} - params_.crank_abs_zero_counts) % cpr;
    if (c < 0) c += cpr;
    in.crank_angle = BinaryAngle::from_raw(static_cast<std::uint32_t>(
        static_cast<std::uint64_t>(round_div(c << 32, cpr)) & 0xFFFFFFFFu));
  }
  in.cadence_rad_s = cadence_.cadence_rad_s();
  in.wheel_speed_mps = wheel_.speed_mps();
  in.dt_s = dt_seconds(raw.dt_us);
  in.assist_level =
      raw.assist_level < law::kMaxAssistLevel ? raw.assist_level : law::kMaxAssistLevel;
  in.brake = raw.brake;
  in.walk = raw.walk;
  out.faults = book_.bits();
  out.cadence_trusted = crank.trusted;
  out.zero_x256 = torque_.zero().zero_x256();
  out.crank_edges = cadence_.tracker().net_edges();
  // Limp speed bound (float twin: same rule, docs/faults.md). Rounded twice to Q8_23:
  // cadence × ratio (≤ 80 rad/s), then × the wheel radius.
  const bool speed_fault =
      book_.active(FaultCode::kWheelSpeedLost) || book_.active(FaultCode::kHallInvalid);
  bool zero = book_.zero_assist();
  if (crank.trusted && (speed_fault || in.wheel_speed_mps == Q8_23::zero())) {
    const Q8_23 bound = mul<Q8_23>(mul<Q8_23>(in.cadence_rad_s, params_.max_wheel_per_crank),
                                   params_.wheel_radius_m);
    const Q8_23 measured = abs(in.wheel_speed_mps);
    in.wheel_speed_mps = bound < measured ? measured : bound;
    out.speed_bounded = true;
  } else if (speed_fault) {
    zero = true;
  }
  if (zero) {
    out.assist_scale = Q8_23::zero();
    in.pedal_torque_nm = Q8_23::zero();
    in.cadence_rad_s = Q8_23::zero();
  } else {
    out.assist_scale = book_.reduced_assist() ? params_.limp_scale : Q8_23::one();
  }
  return out;
}

}  // namespace ebike::fixed
