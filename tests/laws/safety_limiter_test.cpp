// Tests of the safety limiter, float and fixed core, one clause of EN 15194 at a time at 1 kHz
// with synthetic input sequences. The scenarios are typed over the two cores: every sample is
// written in doubles and converted to Q formats for the fixed core (as the daemon does).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "ebike/fixed/host/limiter_convert.hpp"
#include "ebike/fixed/host_convert.hpp"
#include "ebike/fixed/safety_limiter.hpp"
#include "ebike/float/safety_limiter.hpp"

namespace {

using ebike::law::LimiterParams;
using ebike::law::LimiterState;
using ebike::law::SafetyFault;
using ebike::law::SpeedProfile;
using FloatParams = LimiterParams<ebike::flt::Numerics>;

constexpr double kDt = 0.001;  // 1 kHz
constexpr double kKmh = 1.0 / 3.6;
constexpr double kMph = 0.44704;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// One tick of input, in doubles.
struct Sample {
  double pedal_torque_nm = 30.0;
  double crank_angle_rad = 1.0;
  double cadence_rad_s = 8.0;
  double wheel_speed_mps = 4.0;
  double dt_s = kDt;
  std::uint8_t assist_level = 3;
  bool brake = false;
  bool walk = false;
  bool estimate_valid = false;
  double est_rider_torque_nm = 0.0;
  double est_gradient_rad = 0.0;
  double request_nm = 40.0;
};

struct Result {
  double torque_nm = 0.0;
  SafetyFault faults = SafetyFault::kNone;
  bool latched = false;
  LimiterState state = LimiterState::kCutoff;
  bool has(SafetyFault f) const { return ebike::law::any_of(faults, f); }
};

struct FloatCore {
  static constexpr bool kIsFixed = false;
  using Limiter = ebike::flt::SafetyLimiter;
  static Limiter make(const FloatParams& p) { return Limiter(p); }
  static Result step(Limiter& limiter, const Sample& s) {
    ebike::law::AssistInput<ebike::flt::Numerics> in;
    in.pedal_torque_nm = s.pedal_torque_nm;
    in.crank_angle = s.crank_angle_rad;
    in.cadence_rad_s = s.cadence_rad_s;
    in.wheel_speed_mps = s.wheel_speed_mps;
    in.dt_s = s.dt_s;
    in.assist_level = s.assist_level;
    in.brake = s.brake;
    in.walk = s.walk;
    in.estimate_valid = s.estimate_valid;
    in.est_rider_torque_nm = s.est_rider_torque_nm;
    in.est_gradient_rad = s.est_gradient_rad;
    const auto out = limiter.step(in, {s.request_nm});
    return {out.motor_torque_nm, out.faults, out.latched, out.state};
  }
  static void seed(Limiter& limiter, double torque_nm) { limiter.seed(torque_nm); }
  static double distance_m(const Limiter& limiter) { return limiter.distance_since_stop_m(); }
};

// A sensor front-end that cannot produce a number reports a saturated reading; the test maps
// NaN (and ±inf) to a saturated Q value, which the fixed limiter must treat as implausible.
template <ebike::fixed::QFormat Qf>
Qf to_q(double x) {
  if (std::isnan(x)) return Qf::max();
  return ebike::fixed::from_double<Qf>(x);
}

struct FixedCore {
  static constexpr bool kIsFixed = true;
  using Limiter = ebike::fixed::SafetyLimiter;
  using N = ebike::fixed::Numerics;
  static Limiter make(const FloatParams& p) { return Limiter(ebike::fixed::host::to_fixed(p)); }
  static Result step(Limiter& limiter, const Sample& s) {
    ebike::law::AssistInput<N> in;
    in.pedal_torque_nm = to_q<N::Torque>(s.pedal_torque_nm);
    in.crank_angle = ebike::fixed::angle_from_radians(s.crank_angle_rad);
    in.cadence_rad_s = to_q<N::AngularSpeed>(s.cadence_rad_s);
    in.wheel_speed_mps = to_q<N::Speed>(s.wheel_speed_mps);
    in.dt_s = to_q<N::Duration>(s.dt_s);
    in.assist_level = s.assist_level;
    in.brake = s.brake;
    in.walk = s.walk;
    in.estimate_valid = s.estimate_valid;
    in.est_rider_torque_nm = to_q<N::Torque>(s.est_rider_torque_nm);
    in.est_gradient_rad = to_q<N::Gradient>(s.est_gradient_rad);
    const auto out = limiter.step(in, {to_q<N::Torque>(s.request_nm)});
    return {out.motor_torque_nm.to_double(), out.faults, out.latched, out.state};
  }
  static void seed(Limiter& limiter, double torque_nm) { limiter.seed(to_q<N::Torque>(torque_nm)); }
  static double distance_m(const Limiter& limiter) {
    return limiter.distance_since_stop_m().to_double();
  }
};

// Tolerance of one fixed-point output against the float one on the same inputs: a few Q8_23
// LSB per rounded operation plus the accumulated slew rounding (docs/safety.md derives it).
constexpr double kFixedTolNm = 1e-4;
// With the Q16_15 quantisation of the wheel radius in the power cap: 0.5 LSB / r × 50 N·m.
constexpr double kFixedTolPowerNm = 2.5e-3;

template <class Core>
class SafetyLimiterTest : public ::testing::Test {
 protected:
  using Limiter = typename Core::Limiter;

  static double tol() { return Core::kIsFixed ? kFixedTolNm : 1e-12; }

  Limiter make(const FloatParams& p) { return Core::make(p); }
  Result step(Limiter& l, const Sample& s) { return Core::step(l, s); }
  Result run(Limiter& l, const Sample& s, int ticks) {
    Result r;
    for (int i = 0; i < ticks; ++i) r = step(l, s);
    return r;
  }
  static FloatParams no_power_limit() {
    FloatParams p;
    p.max_power_w = 4000.0;
    return p;
  }
};

using Cores = ::testing::Types<FloatCore, FixedCore>;
class CoreNames {
 public:
  template <class T>
  static std::string GetName(int) {
    return T::kIsFixed ? "Fixed" : "Float";
  }
};
TYPED_TEST_SUITE(SafetyLimiterTest, Cores, CoreNames);

// ---------------------------------------------------------------- pedalling / cut-off

// Distances (m) from the tick pedalling stops at 25 km/h until the command is zero and until a
// first-order motor lag of bandwidth wb_rad_s is below 5 % and 1 % of the 50 N·m it carried.
struct CutoffDistances {
  double command_zero_m = -1.0;
  double motor_below_5pct_m = -1.0;
  double motor_below_1pct_m = -1.0;
};

template <class Core>
CutoffDistances measure_cutoff_from_25kmh(double wb_rad_s) {
  FloatParams p;
  p.speed_profile = SpeedProfile::kUsClass3_28mph;  // 25 km/h in the full-assist region
  p.max_power_w = 4000.0;                           // rated torque not power-limited: worst case
  auto limiter = Core::make(p);
  Sample s;
  s.wheel_speed_mps = 25.0 * kKmh;
  s.request_nm = 50.0;
  double motor_nm = 0.0;
  const double alpha = 1.0 - std::exp(-wb_rad_s * kDt);
  for (int i = 0; i < 1500; ++i) motor_nm += alpha * (Core::step(limiter, s).torque_nm - motor_nm);
  CutoffDistances d;
  if (std::fabs(motor_nm - 50.0) > 1e-3) return d;
  s.cadence_rad_s = 0.0;
  s.pedal_torque_nm = 0.0;
  double travelled_m = 0.0;
  for (int i = 0; i < 2000 && d.motor_below_1pct_m < 0.0; ++i) {
    const Result r = Core::step(limiter, s);
    if (r.state != LimiterState::kCutoff) return CutoffDistances{};
    travelled_m += s.wheel_speed_mps * kDt;
    motor_nm += alpha * (r.torque_nm - motor_nm);
    if (d.command_zero_m < 0.0 && r.torque_nm == 0.0) d.command_zero_m = travelled_m;
    if (d.motor_below_5pct_m < 0.0 && motor_nm < 0.05 * 50.0) d.motor_below_5pct_m = travelled_m;
    if (d.motor_below_1pct_m < 0.0 && motor_nm < 0.01 * 50.0) d.motor_below_1pct_m = travelled_m;
  }
  return d;
}

TYPED_TEST(SafetyLimiterTest, CutoffFrom25kmhWithinHalfMetre) {
  // GIVEN 50 N·m at 25 km/h and a motor lag of 2π·10 rad/s (slowest) WHEN pedalling stops THEN the command is zero within 0.15 m and the motor torque is below 5 % within 0.5 m (below 1 % within the legal 2 m)
  const CutoffDistances slow = measure_cutoff_from_25kmh<TypeParam>(2.0 * std::numbers::pi * 10.0);
  ASSERT_GT(slow.command_zero_m, 0.0);
  ASSERT_GT(slow.motor_below_5pct_m, 0.0);
  ASSERT_GT(slow.motor_below_1pct_m, 0.0);
  EXPECT_LE(slow.command_zero_m, 0.15);
  EXPECT_LE(slow.motor_below_5pct_m, 0.5);
  EXPECT_LE(slow.motor_below_1pct_m, 2.0);
  std::printf("[cut-off %s, Wb 2pi*10] command zero %.4f m, motor <5%% %.4f m, <1%% %.4f m\n",
              TypeParam::kIsFixed ? "fixed" : "float", slow.command_zero_m, slow.motor_below_5pct_m,
              slow.motor_below_1pct_m);
}

TYPED_TEST(SafetyLimiterTest, CutoffFrom25kmhFastMotorBelowOnePercentWithinHalfMetre) {
  // GIVEN 50 N·m at 25 km/h and a motor lag of 2π·50 rad/s WHEN pedalling stops THEN the motor torque is below 1 % within 0.5 m
  const CutoffDistances fast = measure_cutoff_from_25kmh<TypeParam>(2.0 * std::numbers::pi * 50.0);
  ASSERT_GT(fast.motor_below_1pct_m, 0.0);
  EXPECT_LE(fast.motor_below_1pct_m, 0.5);
  std::printf("[cut-off %s, Wb 2pi*50] command zero %.4f m, motor <5%% %.4f m, <1%% %.4f m\n",
              TypeParam::kIsFixed ? "fixed" : "float", fast.command_zero_m, fast.motor_below_5pct_m,
              fast.motor_below_1pct_m);
}

TYPED_TEST(SafetyLimiterTest, CutoffRampFallsAtFastRate) {
  // GIVEN 50 N·m while pedalling WHEN the cadence drops to zero THEN each tick falls by max_torque·dt/ramp = 2.5 N·m
  auto limiter = this->make(this->no_power_limit());
  Sample s;
  s.request_nm = 50.0;
  s.wheel_speed_mps = 3.0;
  this->run(limiter, s, 1200);
  s.cadence_rad_s = 0.2;
  s.pedal_torque_nm = 2.0;
  const Result r1 = this->step(limiter, s);
  EXPECT_NEAR(r1.torque_nm, 47.5, this->tol());
  EXPECT_TRUE(r1.has(SafetyFault::kNotPedalling));
  const Result r2 = this->step(limiter, s);
  EXPECT_NEAR(r2.torque_nm, 45.0, this->tol());
}

TYPED_TEST(SafetyLimiterTest, CutoffDistanceBackstopForcesZero) {
  // GIVEN a mis-tuned 0.5 s cut-off ramp WHEN pedalling stops at 20 km/h THEN the output is forced to zero once 0.25 m have been rolled
  FloatParams p = this->no_power_limit();
  p.cutoff_ramp_s = 0.5;
  auto limiter = this->make(p);
  Sample s;
  s.wheel_speed_mps = 20.0 * kKmh;
  s.request_nm = 50.0;
  this->run(limiter, s, 1200);
  s.cadence_rad_s = 0.0;
  s.pedal_torque_nm = 0.0;
  double travelled_m = 0.0;
  int ticks = 0;
  Result r;
  do {
    r = this->step(limiter, s);
    travelled_m += s.wheel_speed_mps * kDt;
    ++ticks;
  } while (r.torque_nm > 0.0 && ticks < 1000);
  EXPECT_TRUE(r.has(SafetyFault::kCutoffDistance));
  EXPECT_NEAR(travelled_m, 0.25, s.wheel_speed_mps * kDt + 1e-9);
  EXPECT_GE(TypeParam::distance_m(limiter), 0.25 - 1e-6);
}

TYPED_TEST(SafetyLimiterTest, BackwardPedallingGivesNoAssist) {
  // GIVEN the rider pedals backwards WHEN the law asks for torque THEN the output stays zero
  auto limiter = this->make(FloatParams{});
  Sample s;
  s.cadence_rad_s = -6.0;
  s.pedal_torque_nm = 0.0;
  const Result r = this->run(limiter, s, 300);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_TRUE(r.has(SafetyFault::kNotPedalling));
}

TYPED_TEST(SafetyLimiterTest, TorqueStartOnlyAtLowSpeedAndWhenEnabled) {
  // GIVEN zero cadence and 20 N·m of pedal torque WHEN at standstill / at 3 m/s / with torque start disabled THEN assist / no assist / no assist
  Sample s;
  s.cadence_rad_s = 0.0;
  s.pedal_torque_nm = 20.0;
  s.wheel_speed_mps = 0.0;
  {
    auto limiter = this->make(FloatParams{});
    EXPECT_NEAR(this->run(limiter, s, 100).torque_nm, 100 * 0.05, this->tol());
  }
  {
    auto limiter = this->make(FloatParams{});
    s.wheel_speed_mps = 3.0;
    EXPECT_EQ(this->run(limiter, s, 100).torque_nm, 0.0);
    s.wheel_speed_mps = 0.0;
  }
  {
    FloatParams p;
    p.torque_start_enabled = false;
    auto limiter = this->make(p);
    EXPECT_EQ(this->run(limiter, s, 100).torque_nm, 0.0);
  }
}

TYPED_TEST(SafetyLimiterTest, AssistLevelZeroGivesNoAssist) {
  // GIVEN assist level 0 WHEN pedalling and the law asks for torque THEN the output stays zero
  auto limiter = this->make(FloatParams{});
  Sample s;
  s.assist_level = 0;
  const Result r = this->run(limiter, s, 300);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_TRUE(r.has(SafetyFault::kAssistOff));
}

// ---------------------------------------------------------------- speed fade

struct FadePoint {
  double below_limit_fraction_of_band;  // (limit - v) / band
  double expected_fraction;             // of max torque
};

TYPED_TEST(SafetyLimiterTest, FadeProfileValuesForEachProfile) {
  // GIVEN each speed profile and a 2 km/h band WHEN seeded at full torque at speeds across the band THEN the output is max_torque × (limit − v)/band, zero at and above the limit
  const struct {
    SpeedProfile profile;
    double limit_mps;
  } profiles[] = {{SpeedProfile::kEn15194_25kmh, 25.0 * kKmh},
                  {SpeedProfile::kUsClass1_20mph, 20.0 * kMph},
                  {SpeedProfile::kUsClass3_28mph, 28.0 * kMph}};
  const FadePoint points[] = {{1.5, 1.0}, {1.0, 1.0}, {0.75, 0.75}, {0.5, 0.5},
                              {0.1, 0.1}, {0.0, 0.0}, {-0.5, 0.0},  {-4.0, 0.0}};
  for (const auto& prof : profiles) {
    FloatParams p = this->no_power_limit();
    p.speed_profile = prof.profile;
    const double band = p.fade_band_mps;
    for (const auto& pt : points) {
      auto limiter = this->make(p);
      TypeParam::seed(limiter, 50.0);
      Sample s;
      s.request_nm = 50.0;
      s.wheel_speed_mps = prof.limit_mps - pt.below_limit_fraction_of_band * band;
      const Result r = this->step(limiter, s);
      EXPECT_NEAR(r.torque_nm, 50.0 * pt.expected_fraction, this->tol())
          << "profile " << static_cast<int>(prof.profile) << " v " << s.wheel_speed_mps;
      if (pt.below_limit_fraction_of_band <= 0.0) {
        EXPECT_EQ(r.torque_nm, 0.0);
        EXPECT_TRUE(r.has(SafetyFault::kOverSpeed));
      }
    }
  }
}

TYPED_TEST(SafetyLimiterTest, FadeIsMonotonicAcrossTheBand) {
  // GIVEN a slow speed ramp from 20 to 27 km/h under full demand WHEN stepping THEN the output never rises with speed inside the band and is zero from 25 km/h
  auto limiter = this->make(this->no_power_limit());
  Sample s;
  s.request_nm = 50.0;
  s.wheel_speed_mps = 20.0 * kKmh;
  this->run(limiter, s, 1200);
  double previous = 50.0;
  for (int i = 0; i < 7000; ++i) {
    s.wheel_speed_mps = (20.0 + 7.0 * i / 7000.0) * kKmh;
    const Result r = this->step(limiter, s);
    EXPECT_LE(r.torque_nm, previous + 1e-9);
    if (s.wheel_speed_mps >= 25.0 * kKmh + 1e-6) {
      EXPECT_EQ(r.torque_nm, 0.0);
    }
    previous = r.torque_nm;
  }
}

// ---------------------------------------------------------------- slew

TYPED_TEST(SafetyLimiterTest, RiseRateRespected) {
  // GIVEN a step request 0 → 50 N·m WHEN pedalling THEN the output rises by rise_rate·dt = 0.05 N·m per tick and reaches 50 after 1 s
  auto limiter = this->make(this->no_power_limit());
  Sample s;
  s.request_nm = 50.0;
  double previous = 0.0;
  for (int i = 1; i <= 1000; ++i) {
    const Result r = this->step(limiter, s);
    EXPECT_LE(r.torque_nm - previous, 0.05 + this->tol());
    EXPECT_NEAR(r.torque_nm, 0.05 * i, 10 * this->tol());
    previous = r.torque_nm;
  }
  EXPECT_NEAR(previous, 50.0, 10 * this->tol());
}

TYPED_TEST(SafetyLimiterTest, FallRateRespectedWhilePedalling) {
  // GIVEN 50 N·m WHEN the law drops its request to zero while the rider still pedals THEN the output falls by fall_rate·dt = 0.1 N·m per tick
  auto limiter = this->make(this->no_power_limit());
  Sample s;
  s.request_nm = 50.0;
  this->run(limiter, s, 1100);
  s.request_nm = 0.0;
  const Result r1 = this->step(limiter, s);
  EXPECT_NEAR(r1.torque_nm, 49.9, this->tol());
  EXPECT_TRUE(r1.has(SafetyFault::kSlewLimited));
  const Result r = this->run(limiter, s, 99);
  EXPECT_NEAR(r.torque_nm, 40.0, 100 * this->tol());
  EXPECT_EQ(r.state, LimiterState::kAssist);
}

TYPED_TEST(SafetyLimiterTest, AlternatingRequestDoesNotHunt) {
  // GIVEN a law alternating 0 / 50 N·m every tick WHEN stepping THEN no output change exceeds the rise or fall rate
  auto limiter = this->make(this->no_power_limit());
  Sample s;
  double previous = 0.0;
  for (int i = 0; i < 2000; ++i) {
    s.request_nm = (i % 2 == 0) ? 50.0 : 0.0;
    const Result r = this->step(limiter, s);
    EXPECT_LE(r.torque_nm - previous, 0.05 + this->tol());
    EXPECT_GE(r.torque_nm - previous, -0.1 - this->tol());
    previous = r.torque_nm;
  }
}

TYPED_TEST(SafetyLimiterTest, RatesScaleWithTheTick) {
  // GIVEN a 100 Hz tick (dt = 10 ms) WHEN rising from zero and then cutting off THEN the rise is 0.5 N·m per tick and the 50 N·m cut-off ramp ends after 2 ticks (20 ms)
  auto limiter = this->make(this->no_power_limit());
  Sample s;
  s.dt_s = 0.010;
  s.request_nm = 50.0;
  EXPECT_NEAR(this->step(limiter, s).torque_nm, 0.5, this->tol());
  EXPECT_NEAR(this->run(limiter, s, 120).torque_nm, 50.0, 100 * this->tol());
  s.cadence_rad_s = 0.0;
  s.pedal_torque_nm = 0.0;
  EXPECT_NEAR(this->step(limiter, s).torque_nm, 25.0, 100 * this->tol());
  EXPECT_LE(this->step(limiter, s).torque_nm, 100 * this->tol());
}

TYPED_TEST(SafetyLimiterTest, SeedGivesBumplessHandOver) {
  // GIVEN seed(30 N·m) WHEN the new law asks 30 N·m on its first tick THEN the output is 30 at once; a seed above rated clamps to 50 N·m (and a NaN seed, float, to zero)
  auto limiter = this->make(this->no_power_limit());
  TypeParam::seed(limiter, 30.0);
  Sample s;
  s.request_nm = 30.0;
  EXPECT_NEAR(this->step(limiter, s).torque_nm, 30.0, this->tol());
  TypeParam::seed(limiter, 500.0);
  s.request_nm = 200.0;
  const Result r = this->step(limiter, s);
  EXPECT_NEAR(r.torque_nm, 50.0, this->tol());
  EXPECT_TRUE(r.has(SafetyFault::kTorqueLimited));
  if constexpr (!TypeParam::kIsFixed) {
    limiter.seed(kNaN);
    EXPECT_EQ(limiter.output_nm(), 0.0);
  }
}

// ---------------------------------------------------------------- walk assist

TYPED_TEST(SafetyLimiterTest, WalkAssistCappedAt6kmhAndOnlyWhileHeld) {
  // GIVEN walk held without pedalling WHEN walking at 1 m/s, 5.5 km/h, 6 km/h and on release THEN 15 N·m cap, half in the fade, zero at 6 km/h, zero within 20 ms of release
  auto limiter = this->make(FloatParams{});
  Sample s;
  s.walk = true;
  s.cadence_rad_s = 0.0;
  s.pedal_torque_nm = 0.0;
  s.wheel_speed_mps = 1.0;
  s.request_nm = 40.0;
  Result r = this->run(limiter, s, 500);
  EXPECT_NEAR(r.torque_nm, 15.0, this->tol());
  EXPECT_EQ(r.state, LimiterState::kWalk);
  s.wheel_speed_mps = 5.5 * kKmh;
  r = this->step(limiter, s);
  EXPECT_NEAR(r.torque_nm, 7.5, this->tol());
  s.wheel_speed_mps = 6.0 * kKmh;
  r = this->step(limiter, s);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_TRUE(r.has(SafetyFault::kOverSpeed));
  // Release at 1 m/s after walking a while.
  s.wheel_speed_mps = 1.0;
  this->run(limiter, s, 500);
  s.walk = false;
  int ticks = 0;
  do {
    r = this->step(limiter, s);
    ++ticks;
  } while (r.torque_nm > 0.0 && ticks < 100);
  EXPECT_LE(ticks, 20);
  EXPECT_TRUE(r.has(SafetyFault::kNotPedalling));
}

TYPED_TEST(SafetyLimiterTest, WalkHeldWhilePedallingStillCappedAt6kmh) {
  // GIVEN walk held while pedalling at 15 km/h WHEN the law asks 40 N·m THEN the output is zero (the 6 km/h walk cap wins)
  auto limiter = this->make(FloatParams{});
  Sample s;
  s.walk = true;
  s.wheel_speed_mps = 15.0 * kKmh;
  const Result r = this->run(limiter, s, 200);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_TRUE(r.has(SafetyFault::kOverSpeed));
}

// ---------------------------------------------------------------- brake

TYPED_TEST(SafetyLimiterTest, BrakeCutsImmediatelyAndRestartsFromZero) {
  // GIVEN 50 N·m of assist WHEN the brake lever is pulled THEN the output is zero the same tick, and after release rises again at the rise rate without a reset
  auto limiter = this->make(this->no_power_limit());
  Sample s;
  s.request_nm = 50.0;
  this->run(limiter, s, 1100);
  s.brake = true;
  Result r = this->step(limiter, s);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_EQ(r.state, LimiterState::kBraking);
  EXPECT_FALSE(r.latched);
  s.brake = false;
  r = this->step(limiter, s);
  EXPECT_NEAR(r.torque_nm, 0.05, this->tol());
}

// ---------------------------------------------------------------- rated torque and power

TYPED_TEST(SafetyLimiterTest, PowerCapHoldsAcrossSpeeds) {
  // GIVEN a 250 W, 0.35 m wheel limiter seeded at full torque WHEN asked 50 N·m at speeds 0.5..6.9 m/s THEN torque × v / r ≤ 250 W and equals P·r/v where it binds
  const FloatParams p;
  for (double v = 0.5; v < 6.9; v += 0.25) {
    auto limiter = this->make(p);
    TypeParam::seed(limiter, 50.0);
    Sample s;
    s.request_nm = 50.0;
    s.wheel_speed_mps = v;
    const Result r = this->step(limiter, s);
    const double power_w = r.torque_nm * v / p.wheel_radius_m;
    EXPECT_LE(power_w, 250.0 * (1.0 + 1e-4)) << "v " << v;
    const double fade = std::min(1.0, (25.0 * kKmh - v) / p.fade_band_mps) * 50.0;
    const double expected = std::min({50.0, 250.0 * 0.35 / v, fade});
    // The fixed core's wheel radius is a Q16_15 (0.35 → rel. error 1.7e-5).
    EXPECT_NEAR(r.torque_nm, expected, TypeParam::kIsFixed ? kFixedTolPowerNm : 1e-9) << "v " << v;
    if (250.0 * 0.35 / v < 50.0) {
      EXPECT_TRUE(r.has(SafetyFault::kPowerLimited));
    }
  }
}

TYPED_TEST(SafetyLimiterTest, RatedTorqueCapAndNegativeClamp) {
  // GIVEN requests of 120 N·m and −20 N·m (in the plausible range) WHEN pedalling THEN the output is clamped to 50 N·m and to 0, flagged, not latched
  auto limiter = this->make(this->no_power_limit());
  Sample s;
  s.request_nm = 120.0;
  Result r = this->run(limiter, s, 1200);
  EXPECT_NEAR(r.torque_nm, 50.0, this->tol());
  EXPECT_TRUE(r.has(SafetyFault::kTorqueLimited));
  s.request_nm = -20.0;
  r = this->run(limiter, s, 600);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_FALSE(r.latched);
}

// ---------------------------------------------------------------- invalid inputs, latching

struct BadField {
  const char* name;
  void (*apply)(Sample&, double);
  SafetyFault bit;
  bool float_only;
};

const BadField kBadFields[] = {
    {"pedal_torque", [](Sample& s, double x) { s.pedal_torque_nm = x; },
     SafetyFault::kBadPedalTorque, false},
    {"crank_angle", [](Sample& s, double x) { s.crank_angle_rad = x; }, SafetyFault::kBadCrankAngle,
     true},
    {"cadence", [](Sample& s, double x) { s.cadence_rad_s = x; }, SafetyFault::kBadCadence, false},
    {"wheel_speed", [](Sample& s, double x) { s.wheel_speed_mps = x; }, SafetyFault::kBadWheelSpeed,
     false},
    {"dt", [](Sample& s, double x) { s.dt_s = x; }, SafetyFault::kBadDt, false},
    {"est_torque",
     [](Sample& s, double x) {
       s.estimate_valid = true;
       s.est_rider_torque_nm = x;
     },
     SafetyFault::kBadEstimate, false},
    {"est_gradient",
     [](Sample& s, double x) {
       s.estimate_valid = true;
       s.est_gradient_rad = x;
     },
     SafetyFault::kBadEstimate, false},
    {"request", [](Sample& s, double x) { s.request_nm = x; }, SafetyFault::kBadCommand, false},
};

TYPED_TEST(SafetyLimiterTest, NonFiniteInEveryFieldGivesZeroAndFault) {
  // GIVEN steady assist WHEN any input field or the request is NaN, +inf or −inf THEN the output is zero the same tick with that field's fault bit, latched
  for (const auto& field : kBadFields) {
    if (field.float_only && TypeParam::kIsFixed) continue;  // every binary angle is valid
    for (const double bad : {kNaN, kInf, -kInf}) {
      auto limiter = this->make(this->no_power_limit());
      Sample s;
      this->run(limiter, s, 500);
      Sample b = s;
      field.apply(b, bad);
      const Result r = this->step(limiter, b);
      EXPECT_EQ(r.torque_nm, 0.0) << field.name << " " << bad;
      EXPECT_TRUE(r.has(field.bit)) << field.name << " " << bad;
      EXPECT_TRUE(r.latched) << field.name << " " << bad;
      EXPECT_EQ(r.state, LimiterState::kLatched);
    }
  }
}

TYPED_TEST(SafetyLimiterTest, OutOfRangeInputsGiveZeroAndFault) {
  // GIVEN steady assist WHEN a field is finite but implausible (level 6, dt 0 / −1 ms / 0.2 s, torque 300, cadence −40, speed 50, request 250) THEN zero, fault bit, latched
  struct Case {
    void (*apply)(Sample&);
    SafetyFault bit;
  };
  const Case cases[] = {
      {[](Sample& s) { s.assist_level = 6; }, SafetyFault::kBadAssistLevel},
      {[](Sample& s) { s.assist_level = 255; }, SafetyFault::kBadAssistLevel},
      {[](Sample& s) { s.dt_s = 0.0; }, SafetyFault::kBadDt},
      {[](Sample& s) { s.dt_s = -0.001; }, SafetyFault::kBadDt},
      {[](Sample& s) { s.dt_s = 0.2; }, SafetyFault::kBadDt},
      {[](Sample& s) { s.pedal_torque_nm = 300.0; }, SafetyFault::kBadPedalTorque},
      {[](Sample& s) { s.cadence_rad_s = -40.0; }, SafetyFault::kBadCadence},
      {[](Sample& s) { s.wheel_speed_mps = 50.0; }, SafetyFault::kBadWheelSpeed},
      {[](Sample& s) { s.request_nm = 250.0; }, SafetyFault::kBadCommand},
      {[](Sample& s) { s.request_nm = -1e9; }, SafetyFault::kBadCommand},
  };
  for (const auto& c : cases) {
    auto limiter = this->make(FloatParams{});
    Sample s;
    this->run(limiter, s, 500);
    c.apply(s);
    const Result r = this->step(limiter, s);
    EXPECT_EQ(r.torque_nm, 0.0);
    EXPECT_TRUE(r.has(c.bit)) << std::hex << ebike::law::to_bits(r.faults);
    EXPECT_TRUE(r.latched);
  }
}

TYPED_TEST(SafetyLimiterTest, LatchedFaultStaysUntilRiderReset) {
  // GIVEN a NaN request latched a fault WHEN inputs return to normal for 2 s THEN the output stays zero; after rider_reset() assist ramps up again from zero
  auto limiter = this->make(FloatParams{});
  Sample s;
  this->run(limiter, s, 500);
  Sample b = s;
  b.request_nm = kNaN;
  this->step(limiter, b);
  Result r = this->run(limiter, s, 2000);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_TRUE(r.latched);
  EXPECT_TRUE(r.has(SafetyFault::kBadCommand));  // the latched reason is still reported
  EXPECT_TRUE(limiter.latched());
  limiter.rider_reset();
  EXPECT_FALSE(limiter.latched());
  r = this->step(limiter, s);
  EXPECT_FALSE(r.latched);
  EXPECT_NEAR(r.torque_nm, 0.05, this->tol());
}

TYPED_TEST(SafetyLimiterTest, NonHazardousConditionsClearByThemselves) {
  // GIVEN over speed, then not pedalling, then braking WHEN each condition ends THEN assist returns without a rider reset
  auto limiter = this->make(FloatParams{});
  Sample s;
  s.request_nm = 20.0;
  Sample over = s;
  over.wheel_speed_mps = 30.0 * kKmh;
  EXPECT_EQ(this->run(limiter, over, 300).torque_nm, 0.0);
  EXPECT_GT(this->run(limiter, s, 300).torque_nm, 0.0);
  Sample coast = s;
  coast.cadence_rad_s = 0.0;
  coast.pedal_torque_nm = 0.0;
  EXPECT_EQ(this->run(limiter, coast, 300).torque_nm, 0.0);
  EXPECT_GT(this->run(limiter, s, 300).torque_nm, 0.0);
  Sample braking = s;
  braking.brake = true;
  EXPECT_EQ(this->run(limiter, braking, 10).torque_nm, 0.0);
  const Result r = this->run(limiter, s, 500);
  EXPECT_NEAR(r.torque_nm, 20.0, this->tol());
  EXPECT_FALSE(limiter.latched());
}

TYPED_TEST(SafetyLimiterTest, InvalidConfigIsPermanent) {
  // GIVEN a walk cap of 10 km/h (above EN 15194) WHEN stepping, even after rider_reset() THEN zero torque with kBadConfig
  FloatParams p;
  p.walk_max_speed_mps = 10.0 * kKmh;
  auto limiter = this->make(p);
  Sample s;
  Result r = this->run(limiter, s, 100);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_TRUE(r.has(SafetyFault::kBadConfig));
  limiter.rider_reset();
  r = this->run(limiter, s, 100);
  EXPECT_EQ(r.torque_nm, 0.0);
  EXPECT_TRUE(r.latched);
}

TYPED_TEST(SafetyLimiterTest, RandomGarbageNeverEscapesTheEnvelope) {
  // GIVEN 200 000 ticks of seeded random inputs (garbage, NaN, inf, edge values) with periodic resets WHEN stepping THEN the torque is always finite, in [0, 50], within the power and speed caps, and zero on brake or fault
  const FloatParams p;
  auto limiter = this->make(p);
  std::mt19937_64 rng(0x5AFE7Eu);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  std::uniform_int_distribution<int> pick(0, 19);
  const auto value = [&](double typical) {
    switch (pick(rng)) {
      case 0:
        return kNaN;
      case 1:
        return kInf;
      case 2:
        return -kInf;
      case 3:
        return uni(rng) * 1e6;
      case 4:
        return 0.0;
      default:
        return typical * (0.5 + 0.5 * uni(rng)) + typical * 0.2 * uni(rng);
    }
  };
  int nonzero = 0;
  for (int i = 0; i < 200000; ++i) {
    Sample s;
    s.pedal_torque_nm = value(40.0);
    s.crank_angle_rad = value(3.0);
    s.cadence_rad_s = value(8.0);
    s.wheel_speed_mps = value(7.0);
    s.dt_s = pick(rng) < 18 ? kDt : value(0.01);
    s.assist_level = static_cast<std::uint8_t>(pick(rng) < 19 ? pick(rng) % 6 : pick(rng) * 13);
    s.brake = pick(rng) == 0;
    s.walk = pick(rng) < 2;
    s.request_nm = value(60.0);
    const Result r = this->step(limiter, s);
    ASSERT_TRUE(std::isfinite(r.torque_nm));
    ASSERT_GE(r.torque_nm, 0.0);
    ASSERT_LE(r.torque_nm, 50.0);
    if (r.torque_nm > 0.0) {
      ++nonzero;
      ASSERT_FALSE(s.brake);
      ASSERT_FALSE(r.latched);
      ASSERT_TRUE(std::isfinite(s.wheel_speed_mps));
      ASSERT_LT(s.wheel_speed_mps, 25.0 * kKmh);
      if (s.walk) {
        ASSERT_LT(s.wheel_speed_mps, 6.0 * kKmh);
      }
      if (s.wheel_speed_mps > 0.0) {
        ASSERT_LE(r.torque_nm * s.wheel_speed_mps / 0.35, 250.0 * (1.0 + 1e-4));
      }
    }
    if (r.latched && i % 7 == 0) limiter.rider_reset();
  }
  EXPECT_GT(nonzero, 100);  // the sweep did exercise the assist path
}

// ---------------------------------------------------------------- fixed core specifics

class SafetyLimiterFixedTest : public ::testing::Test {};

TEST_F(SafetyLimiterFixedTest, DefaultQParamsEqualConvertedFloatDefaults) {
  // GIVEN the consteval Q defaults of LimiterParams WHEN compared with the host conversion of the float defaults THEN every field is identical
  const auto q_defaults = LimiterParams<ebike::fixed::Numerics>{};
  const auto converted = ebike::fixed::host::to_fixed(FloatParams{});
  EXPECT_EQ(q_defaults.fade_band_mps, converted.fade_band_mps);
  EXPECT_EQ(q_defaults.cadence_threshold_rad_s, converted.cadence_threshold_rad_s);
  EXPECT_EQ(q_defaults.start_torque_nm, converted.start_torque_nm);
  EXPECT_EQ(q_defaults.torque_start_max_speed_mps, converted.torque_start_max_speed_mps);
  EXPECT_EQ(q_defaults.cutoff_ramp_s, converted.cutoff_ramp_s);
  EXPECT_EQ(q_defaults.cutoff_distance_m, converted.cutoff_distance_m);
  EXPECT_EQ(q_defaults.rise_rate_nm_s, converted.rise_rate_nm_s);
  EXPECT_EQ(q_defaults.fall_rate_nm_s, converted.fall_rate_nm_s);
  EXPECT_EQ(q_defaults.walk_max_speed_mps, converted.walk_max_speed_mps);
  EXPECT_EQ(q_defaults.walk_fade_band_mps, converted.walk_fade_band_mps);
  EXPECT_EQ(q_defaults.walk_max_torque_nm, converted.walk_max_torque_nm);
  EXPECT_EQ(q_defaults.max_torque_nm, converted.max_torque_nm);
  EXPECT_EQ(q_defaults.max_power_w, converted.max_power_w);
  EXPECT_EQ(q_defaults.wheel_radius_m, converted.wheel_radius_m);
  EXPECT_EQ(q_defaults.max_dt_s, converted.max_dt_s);
  EXPECT_EQ(q_defaults.max_command_nm, converted.max_command_nm);
  EXPECT_FALSE(ebike::fixed::SafetyLimiter(q_defaults).config_fault());
}

TEST_F(SafetyLimiterFixedTest, SaturatedInputsAreImplausible) {
  // GIVEN steady assist WHEN the wheel speed, cadence, pedal torque or request sits at Q8_23 saturation (±256) THEN zero torque and a latched fault
  using N = ebike::fixed::Numerics;
  using T = N::Torque;
  for (int field = 0; field < 4; ++field) {
    for (const T sat : {T::max(), T::min()}) {
      ebike::fixed::SafetyLimiter limiter{LimiterParams<N>{}};
      ebike::law::AssistInput<N> in;
      in.pedal_torque_nm = T{30.0};
      in.cadence_rad_s = N::AngularSpeed{8.0};
      in.wheel_speed_mps = N::Speed{4.0};
      in.dt_s = N::Duration{0.001};
      in.assist_level = 3;
      ebike::law::AssistCommand<N> cmd{T{20.0}};
      for (int i = 0; i < 200; ++i) limiter.step(in, cmd);
      ASSERT_GT(limiter.output_nm(), T::zero());
      if (field == 0) in.pedal_torque_nm = sat;
      if (field == 1) in.cadence_rad_s = sat;
      if (field == 2) in.wheel_speed_mps = sat;
      if (field == 3) cmd.motor_torque_nm = sat;
      const auto out = limiter.step(in, cmd);
      EXPECT_EQ(out.motor_torque_nm, T::zero()) << field;
      EXPECT_TRUE(out.latched) << field;
      EXPECT_TRUE(ebike::law::is_hazardous(out.faults)) << field;
    }
  }
}

TEST_F(SafetyLimiterFixedTest, NanParamConvertsToBadConfig) {
  // GIVEN a float configuration with a NaN fade band WHEN converted to Q and used THEN the fixed limiter refuses it (kBadConfig), like the float one
  FloatParams p;
  p.fade_band_mps = kNaN;
  EXPECT_TRUE(ebike::flt::SafetyLimiter(p).config_fault());
  EXPECT_TRUE(ebike::fixed::SafetyLimiter(ebike::fixed::host::to_fixed(p)).config_fault());
}

// ---------------------------------------------------------------- float vs fixed

// A synthetic ride: start, accelerate through the fade band, coast, walk, brake, variable dt.
std::vector<Sample> synthetic_ride() {
  std::vector<Sample> ride;
  std::mt19937 rng(1234u);
  std::uniform_real_distribution<double> jitter(-1.0, 1.0);
  double v = 0.0;
  for (int i = 0; i < 40000; ++i) {
    Sample s;
    const double t = i * kDt;
    s.dt_s = kDt * (1.0 + 0.05 * jitter(rng));
    const int phase = i / 5000;
    s.cadence_rad_s = (phase == 3 || phase == 5) ? 0.0 : 7.0 + jitter(rng);
    s.pedal_torque_nm = (phase == 3 || phase == 5) ? 0.0 : 35.0 + 10.0 * std::sin(2.0 * t * 7.0);
    s.request_nm = 20.0 + 25.0 * std::sin(0.9 * t) + 5.0 * jitter(rng);
    s.brake = phase == 6 && (i % 5000) < 300;
    s.walk = phase == 5;
    s.assist_level = static_cast<std::uint8_t>(1 + (i / 3000) % 5);
    if (phase == 0 || phase == 1 || phase == 2) v = std::min(v + 0.0006, 7.4);
    if (phase == 3) v = std::max(v - 0.0004, 3.0);
    if (phase == 4) v = std::min(v + 0.0005, 6.8);
    if (phase == 5) v = std::max(v - 0.002, 1.2);
    if (phase >= 6) v = 4.0 + 2.9 * std::sin(0.5 * t);
    s.wheel_speed_mps = v;
    ride.push_back(s);
  }
  return ride;
}

TEST_F(SafetyLimiterFixedTest, FloatAndFixedAgreeWithinDerivedTolerance) {
  // GIVEN the same 40 s synthetic ride WHEN run through both cores THEN torques agree within 1e-4 N·m on identical parameter values and 2.5e-3 N·m including the wheel-radius quantisation, and the states agree except within one tick of a threshold crossing
  const FloatParams p;
  ebike::flt::SafetyLimiter flt_limiter(p);
  auto fixed_limiter = FixedCore::make(p);
  // The float core runs on the round-tripped parameters too, so that the comparison isolates
  // arithmetic from parameter quantisation (reported separately below).
  const auto q = ebike::fixed::host::to_fixed(p);
  FloatParams p_rt = p;
  p_rt.wheel_radius_m = q.wheel_radius_m.to_double();
  ebike::flt::SafetyLimiter flt_rt(p_rt);
  double max_diff = 0.0;
  double max_diff_rt = 0.0;
  int state_mismatch = 0;
  int power_limited = 0;
  for (const Sample& s : synthetic_ride()) {
    const Result a = FloatCore::step(flt_limiter, s);
    const Result a_rt = FloatCore::step(flt_rt, s);
    const Result b = FixedCore::step(fixed_limiter, s);
    const double diff = std::fabs(a.torque_nm - b.torque_nm);
    const double diff_rt = std::fabs(a_rt.torque_nm - b.torque_nm);
    // Arithmetic alone (same parameter values): the derived tolerance, every tick.
    ASSERT_LE(diff_rt, kFixedTolNm);
    // Including the Q16_15 quantisation of the wheel radius (power cap, carried by the slew).
    ASSERT_LE(diff, kFixedTolPowerNm);
    if (a.has(SafetyFault::kPowerLimited)) ++power_limited;
    max_diff = std::max(max_diff, diff);
    max_diff_rt = std::max(max_diff_rt, diff_rt);
    if (a.state != b.state) ++state_mismatch;
  }
  EXPECT_LE(state_mismatch, 2);
  EXPECT_GT(power_limited, 100);
  std::printf(
      "[float vs fixed] max |dT| %.3g N·m (round-tripped params %.3g), %d power-limited ticks, %d "
      "state mismatches\n",
      max_diff, max_diff_rt, power_limited, state_mismatch);
}

}  // namespace
