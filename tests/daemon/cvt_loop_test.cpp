// ControlLoop on the CVT drivetrain (seed 002) with the cvt_sim backend and in-test CVT
// strategies, in both numerics: riding from standstill, hot swap at one cycle boundary within
// the CVT limiter's MG2 slew, containment of faulting / NaN strategies (safe mode + the
// cvt_safe fallback), invalid frames, garbage measurements, and the drivetrain checks.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "cvt_test_support.hpp"
#include "daemon_test_support.hpp"
#include "ebike/assistd/backends.hpp"
#include "ebike/assistd/control_loop.hpp"
#include "ebike/assistd/cvt_safe_strategy.hpp"
#include "ebike/cvt/control.hpp"
#include "ebike/cvt/ekf.hpp"
#include "ebike/fixed/host/cvt_ekf_convert.hpp"

namespace ebike::assistd {
namespace {

using test::CadenceCvtStrategy;
using test::CvtMisbehaviour;
using test::ScriptedCvtStrategy;

constexpr std::uint32_t kPeriodUs = 1000;  // the cadence law's dt_s (1 kHz, seed 002 sec. 4)
constexpr std::uint32_t kStrategyFaultBit = 1u << 29;
constexpr std::uint32_t kFallbackBit = 1u << 28;
constexpr std::uint32_t kBackendInvalidBit = 1u << 27;

cvt::Scenario scenario(cvt::Scenario s, double duration_s = 0.0) {
  s.dt_s = static_cast<double>(kPeriodUs) * 1e-6;  // one loop period per tick, as make_cvt_sim
  if (duration_s > 0.0) s.duration_s = duration_s;
  return s;
}

class CvtLoopTest : public ::testing::TestWithParam<Numeric> {
 protected:
  std::unique_ptr<ControlLoop> make(Backend& backend, std::unique_ptr<Strategy> initial) {
    return std::make_unique<ControlLoop>(test::test_loop_config(kPeriodUs, GetParam()), backend,
                                         std::move(initial),
                                         std::make_unique<CvtSafeStrategy>(GetParam()));
  }
  std::vector<TelemetryRecord> run_until(ControlLoop& loop, std::uint64_t cycles) {
    std::vector<TelemetryRecord> records;
    EXPECT_TRUE(test::wait_for(
        [&] {
          test::drain(loop.telemetry(), records);
          return loop.cycles() >= cycles;
        },
        std::chrono::seconds(30)));
    loop.stop();
    test::drain(loop.telemetry(), records);
    return records;
  }
  // The limiter's per-tick steps as the loop's limiter computes them (ebike/cvt/limiter.hpp:
  // rate x dt_s, dt_s = period_us x 1e-6 as in ControlLoop), in the numeric's own arithmetic:
  // float the double product; fixed the host converter's word (from_double, nearest), which is
  // what the fixed slew adds. MG2: 2000 x 0.001 = 2 N·m (exact in Q8_23); MG1 3.979 rad/s.
  static double mg2_step_nm(Numeric numeric) {
    const double step = cvt::CvtLimiterParams{}.mg2_max_rate_nm_s * loop_dt_s();
    return numeric == Numeric::kFloat ? step
                                      : fixed::from_double<fixed::cvt::Torque>(step).to_double();
  }
  static double mg1_step_rad_s(Numeric numeric) {
    const double step = cvt::CvtLimiterParams{}.mg1_max_accel_rad_s2 * loop_dt_s();
    return numeric == Numeric::kFloat
               ? step
               : fixed::from_double<fixed::cvt::MotorSpeed>(step).to_double();
  }
  static double loop_dt_s() { return static_cast<double>(kPeriodUs) * 1e-6; }
  // One slew step as both limiters take it: state + clamp(target - state, -step, step). In float
  // the same double operations give the same bits; in fixed the Q words (multiples of 2^-23 or
  // 2^-19, below 2^12) add and subtract exactly in double, so this is the fixed result too.
  static double slew(double state, double target, double step) {
    return state + std::clamp(target - state, -step, step);
  }
};

TEST_P(CvtLoopTest, RidingFromStandstillRaisesTheBikeSpeedAndTheEstimateFollows) {
  // GIVEN the start_from_standstill ride and the cadence law WHEN the loop runs 2 s THEN the true bike speed rose from 0 beyond 0.5 m/s, the estimate follows it within 0.2 m/s, and every record is a finite CVT record
  CvtSimBackend backend(scenario(cvt::scenarios::start_from_standstill()), false);
  ASSERT_DOUBLE_EQ(backend.bike_speed_mps(), 0.0);
  cvt::CadenceControlParams law;
  law.drivetrain = backend.cvt_drivetrain();
  auto loop = make(backend, std::make_unique<CadenceCvtStrategy>(law, GetParam()));
  EXPECT_EQ(loop->drivetrain(), Drivetrain::kCvt);
  loop->start();
  const auto records = run_until(*loop, 2000);
  ASSERT_GE(records.size(), 2000u);
  // The rider's mean crank torque (Deruyter, 35 N·m peak: >= 17.5 N·m) through the MG1 = 0
  // ratio alone drives the wheel with 17.5 x (1 + rho) / K_ring,crank = 58 N·m, 1.66 m/s^2 on
  // 100 kg: 3.3 m/s in 2 s. 0.5 m/s leaves the law's 2 s cadence build-up its room.
  EXPECT_GT(backend.bike_speed_mps(), 0.5);
  const TelemetryRecord& last = records.back();
  EXPECT_TRUE(last.cvt);
  EXPECT_TRUE(last.est_valid);
  EXPECT_NEAR(last.est_bike_speed_mps, backend.bike_speed_mps(), 0.2);
  for (const TelemetryRecord& r : records) {
    ASSERT_TRUE(r.cvt);
    ASSERT_TRUE(std::isfinite(r.cvt_mg1_speed_target_rad_s) && std::isfinite(r.cvt_mg2_torque_nm) &&
                std::isfinite(r.est_cyclist_torque_nm) && std::isfinite(r.est_bike_speed_mps))
        << "cycle " << r.cycle;
    ASSERT_EQ(r.fault_bits & (kStrategyFaultBit | kBackendInvalidBit), 0u) << "cycle " << r.cycle;
  }
  const LoopStatus s = loop->status();
  EXPECT_EQ(s.drivetrain, Drivetrain::kCvt);
  EXPECT_EQ(s.cvt.scheme, cvt::Discretisation::kExplicitEuler);
  EXPECT_GT(s.cvt.bike_speed_mps, 0.5);
  EXPECT_FALSE(s.cvt.safe_mode);
  EXPECT_EQ(s.strategy_faults, 0u);
}

TEST_P(CvtLoopTest, SwapLandsOnOneCycleBoundaryAndTheMg2StepStaysWithinTheSlew) {
  // GIVEN the cadence law climbing WHEN a constant strategy asking MG1 0 and 10 N·m of regeneration is swapped in THEN cycle k ran only the old one, k+1 only the new one (seeded with the command written at k), and from k+1 on every tick's MG2 and MG1 are exactly one slew step of the limiter from the last (MG2 at most mg2_max_rate_nm_s x dt from tick to tick)
  const Numeric numeric = GetParam();
  CvtSimBackend backend(scenario(cvt::scenarios::uphill_constant()), false);
  cvt::CadenceControlParams law;
  law.drivetrain = backend.cvt_drivetrain();
  auto loop = make(backend, std::make_unique<CadenceCvtStrategy>(law, numeric));
  loop->start();
  ASSERT_TRUE(test::wait_for([&] { return loop->cycles() > 300; }, std::chrono::seconds(10)));
  // A regeneration request: the cadence law's support on a forward climb is f_s T_cyc >= 0, so
  // the request is at least 10 N·m = 5 slew steps from what flowed and the slew must act. A
  // torque against the motion is bounded by the torque limit alone (no power bound), and the
  // climb (12 km/h at the start, at most 250 W of MG2 on 5 %) stays below the 23 km/h where the
  // speed fade begins: no envelope clips, so the slew alone decides every tick (asserted).
  constexpr double kNewMg2Nm = -10.0;
  auto incoming = std::make_unique<ScriptedCvtStrategy>("b", 0.0, kNewMg2Nm, numeric);
  ScriptedCvtStrategy* b = incoming.get();  // owned by the loop until it is retired at stop
  ASSERT_EQ(loop->offer(std::move(incoming)), nullptr);
  ASSERT_TRUE(test::wait_for([&] { return !loop->swap_pending(); }));
  const auto records = run_until(*loop, loop->cycles() + 50);
  std::size_t boundary = 0;
  for (std::size_t i = 1; i < records.size(); ++i) {
    ASSERT_EQ(records[i].cycle, records[i - 1].cycle + 1) << "every cycle once, in order";
    if (records[i].strategy_generation != records[i - 1].strategy_generation) {
      ASSERT_EQ(boundary, 0u) << "one swap only";
      boundary = i;
    }
  }
  ASSERT_GT(boundary, 0u);
  ASSERT_GE(records.size() - boundary, 40u);
  const TelemetryRecord& k = records[boundary - 1];
  const TelemetryRecord& k1 = records[boundary];
  EXPECT_EQ(k1.strategy_generation, k.strategy_generation + 1);
  EXPECT_EQ(loop->status().last_swap_cycle, k1.cycle);
  EXPECT_GE(k.cvt_mg2_torque_requested_nm, 0.0) << "cycle k: the cadence law only";
  EXPECT_DOUBLE_EQ(k1.cvt_mg2_torque_requested_nm, kNewMg2Nm) << "cycle k+1: the new one only";
  // Bumpless: the seed is the command that reached the motors at cycle k.
  EXPECT_DOUBLE_EQ(b->seed_mg2_nm.load(), k.cvt_mg2_torque_nm);
  EXPECT_DOUBLE_EQ(b->seed_mg1_rad_s.load(), k.cvt_mg1_speed_target_rad_s);
  ASSERT_GE(k.cvt_mg2_torque_nm, 0.0) << "the support law's MG2 on a forward climb";
  const double mg2_step = mg2_step_nm(numeric);
  const double mg1_step = mg1_step_rad_s(numeric);
  // The step between two records is the slew's one add: in float it rounds to half an ulp of
  // |MG2| < 64 N·m (2^-48), and the test's own subtraction to half an ulp of |d| < 4 (2^-51);
  // in fixed both are exact (Q8_23 words in double).
  constexpr double kAddRoundingNm = 0x1p-48 + 0x1p-51;
  constexpr std::uint32_t kEnvelope =
      cvt::kCvtLimPowerLimited | cvt::kCvtLimSpeedFade | cvt::kCvtLimOverSpeed | cvt::kCvtLimBrake |
      cvt::kCvtLimAssistOff | cvt::kCvtLimEstimateInvalid | cvt::kCvtLimMg1Clamped;
  for (std::size_t i = boundary; i < records.size(); ++i) {
    const TelemetryRecord& r = records[i];
    const TelemetryRecord& prev = records[i - 1];
    ASSERT_EQ(r.cvt_limiter_faults & kEnvelope, 0u) << "cycle " << r.cycle;
    ASSERT_EQ(r.limiter_state, 0u) << "cycle " << r.cycle;
    EXPECT_EQ(r.cvt_mg2_torque_nm, slew(prev.cvt_mg2_torque_nm, kNewMg2Nm, mg2_step))
        << "cycle " << r.cycle;
    EXPECT_LE(std::fabs(r.cvt_mg2_torque_nm - prev.cvt_mg2_torque_nm), mg2_step + kAddRoundingNm)
        << "cycle " << r.cycle;
    EXPECT_EQ(r.cvt_mg1_speed_target_rad_s, slew(prev.cvt_mg1_speed_target_rad_s, 0.0, mg1_step))
        << "cycle " << r.cycle;
  }
  // The slew acted across the boundary (the request was >= 5 steps away) and then arrived.
  EXPECT_EQ(k1.cvt_mg2_torque_nm, k.cvt_mg2_torque_nm - mg2_step);
  EXPECT_EQ(records.back().cvt_mg2_torque_nm, kNewMg2Nm);
  // The plugin-facing crank angle is one turn, [0, 2π) (cvt_io.hpp).
  const double angle = b->last_crank_angle_rad.load();
  EXPECT_GE(angle, 0.0);
  EXPECT_LT(angle, 2.0 * std::numbers::pi);
}

class CvtContainmentTest : public ::testing::TestWithParam<std::tuple<Numeric, CvtMisbehaviour>> {};

TEST_P(CvtContainmentTest, FaultingStrategyGivesTheSafeCommandAndTheFallback) {
  // GIVEN a CVT strategy asking 6 N·m that faults (kFault, NaN, inf, 1e6 N·m) after 300 steps WHEN the loop runs THEN MG2 is 0 from the fault's own tick, the fault is counted and flagged, the cvt_safe fallback runs in the limiter's safe mode from the next cycle with MG1 heading for the freewheel speed, and reset_fault + a new strategy restore support
  const Numeric numeric = std::get<0>(GetParam());
  const CvtMisbehaviour how = std::get<1>(GetParam());
  CvtSimBackend backend(scenario(cvt::scenarios::uphill_constant()), false);
  auto bad = std::make_unique<ScriptedCvtStrategy>("bad", 0.0, 6.0, numeric);
  bad->misbehaviour = how;
  bad->after_steps = 300;
  ControlLoop loop(test::test_loop_config(kPeriodUs, numeric), backend, std::move(bad),
                   std::make_unique<CvtSafeStrategy>(numeric));
  loop.start();
  std::vector<TelemetryRecord> records;
  ASSERT_TRUE(test::wait_for(
      [&] {
        test::drain(loop.telemetry(), records);
        return loop.status().fallback_active && loop.cycles() > 600;
      },
      std::chrono::seconds(10)));
  const LoopStatus s = loop.status();
  EXPECT_EQ(s.strategy_faults, 1u);
  EXPECT_TRUE(s.cvt.safe_mode);
  EXPECT_DOUBLE_EQ(s.cvt.mg2_torque_nm, 0.0);
  EXPECT_EQ(loop.active_strategy()->name(), CvtSafeStrategy::kName);
  const bool latches = how != CvtMisbehaviour::kFault;  // a corrupted command latches the limiter
  EXPECT_EQ(s.limiter_latched, latches);
  std::size_t fault = 0;
  for (std::size_t i = 0; i < records.size(); ++i) {
    if ((records[i].fault_bits & kStrategyFaultBit) != 0u) {
      fault = i;
      break;
    }
  }
  ASSERT_GT(fault, 0u);
  EXPECT_EQ(records[fault].cycle, s.last_strategy_fault_cycle);
  EXPECT_GT(records[fault - 1].cvt_mg2_torque_nm, 1.0) << "support flowed before the fault";
  EXPECT_DOUBLE_EQ(records[fault].cvt_mg2_torque_nm, 0.0) << "MG2 off on the fault's own tick";
  EXPECT_EQ(records[fault].limiter_state, 1u);
  ASSERT_LT(fault + 100, records.size());
  for (std::size_t i = fault + 1; i < records.size(); ++i) {
    const TelemetryRecord& r = records[i];
    EXPECT_EQ(r.strategy_generation, records[fault].strategy_generation + 1);
    EXPECT_NE(r.fault_bits & kFallbackBit, 0u);
    EXPECT_EQ(r.limiter_state, 1u) << "safe mode while the fallback runs";
    EXPECT_DOUBLE_EQ(r.cvt_mg2_torque_nm, 0.0);
    ASSERT_TRUE(std::isfinite(r.cvt_mg1_speed_target_rad_s));
  }
  // MG1 in safe mode ramps to the freewheel speed at the safe step, max(1.25 x 2 max / T_safe,
  // mg1_max_accel_rad_s2) x dt = 4.97 rad/s per tick (ebike/cvt/limiter.hpp), so it covers the largest gap (2 max) within
  // T_safe = 200 ms = 200 ticks (0.8 T_safe; the 25 % is for the target moving). From then on it
  // sits on the target every tick: the target is 14.6 w_wheel, and to outrun the ramp the wheel
  // would have to change by 4.97 / 14.6 = 0.34 rad/s in 1 ms (119 m/s^2 at the bike; braking at
  // 1 g is 9.8). So: every tick after the fault is the slew's step (MG1 moves by at most the safe
  // step: half an ulp of |MG1| < 512 rad/s, 2^-44, for the float add), and from fault + 200 on
  // the limiter reports no MG1 slew (kCvtLimMg1Slew clear: the target reached, exactly).
  const cvt::CvtLimiterParams lp{};
  const double safe_step =
      std::max(1.25 * 2.0 * lp.mg1_max_speed_rad_s / lp.safe_stop_time_s, lp.mg1_max_accel_rad_s2) *
      (static_cast<double>(kPeriodUs) * 1e-6);
  const double safe_step_bound =
      numeric == Numeric::kFloat
          ? safe_step + 0x1p-44
          : fixed::from_double<fixed::cvt::MotorSpeed>(safe_step).to_double();
  const auto settled = static_cast<std::size_t>(
      std::lround(lp.safe_stop_time_s * 1e6 / static_cast<double>(kPeriodUs)));  // 200 ticks
  ASSERT_LT(fault + settled + 1, records.size());
  for (std::size_t i = fault + 1; i < records.size(); ++i) {
    const double d =
        records[i].cvt_mg1_speed_target_rad_s - records[i - 1].cvt_mg1_speed_target_rad_s;
    EXPECT_LE(std::fabs(d), safe_step_bound) << "cycle " << records[i].cycle;
    if (i >= fault + settled) {
      EXPECT_EQ(records[i].cvt_limiter_faults & cvt::kCvtLimMg1Slew, 0u)
          << "cycle " << records[i].cycle << ": MG1 on the freewheel target";
    }
  }

  // Recovery: reset the latches, swap in a good strategy.
  const std::uint64_t ticket = loop.request_fault_reset();
  ASSERT_TRUE(test::wait_for([&] { return loop.fault_reset_done(ticket); }));
  ASSERT_EQ(loop.offer(std::make_unique<ScriptedCvtStrategy>("good", 0.0, 6.0, numeric)), nullptr);
  ASSERT_TRUE(test::wait_for([&] {
    loop.collect_retired();
    const LoopStatus now = loop.status();
    return !now.fallback_active && !now.cvt.safe_mode && now.cvt.mg2_torque_nm > 1.0;
  }));
  loop.stop();
}

TEST_P(CvtLoopTest, InvalidFramesForceTheSafeMode) {
  // GIVEN a cvt_sim ride of 0.2 s that does not loop WHEN it ends THEN every later record flags backend_invalid with MG2 0 in the limiter's safe mode
  CvtSimBackend backend(scenario(cvt::scenarios::uphill_constant(), 0.2), false);
  auto loop = make(backend, std::make_unique<ScriptedCvtStrategy>("a", 0.0, 6.0, GetParam()));
  loop->start();
  const auto records = run_until(*loop, 400);
  ASSERT_TRUE(backend.status().finished);
  std::size_t invalid = 0;
  for (const TelemetryRecord& r : records) {
    if ((r.fault_bits & kBackendInvalidBit) == 0u) continue;
    ++invalid;
    EXPECT_DOUBLE_EQ(r.cvt_mg2_torque_nm, 0.0) << "cycle " << r.cycle;
    EXPECT_EQ(r.limiter_state, 1u) << "cycle " << r.cycle;
  }
  EXPECT_GE(invalid, 150u);  // 400 cycles, the ride ends after 200
}

// The cvt_sim ride with a gap in the measurements: frames of ticks [gap_from, gap_to) are
// marked invalid (the simulator keeps running on the loop's commands); records the simulator's
// true crank speed at every tick (fixed array: no allocation on the loop thread).
class GappedCvtBackend final : public Backend {
 public:
  static constexpr std::size_t kMaxTicks = 8192;
  GappedCvtBackend(const cvt::Scenario& s, std::size_t gap_from, std::size_t gap_to)
      : inner_(s, false), gap_from_(gap_from), gap_to_(gap_to) {}
  void read(BackendFrame& frame) noexcept override { frame.valid = false; }
  void write(double /*motor_torque_nm*/) noexcept override {}
  void read_cvt(CvtFrame& frame) noexcept override {
    inner_.read_cvt(frame);
    const std::size_t n = ticks_.fetch_add(1);
    if (n < kMaxTicks) crank_rad_s_[n] = inner_.crank_speed_rad_s();
    if (n >= gap_from_ && n < gap_to_) frame.valid = false;
  }
  void write_cvt(const cvt::Command& command) noexcept override { inner_.write_cvt(command); }
  [[nodiscard]] Drivetrain drivetrain() const noexcept override { return Drivetrain::kCvt; }
  [[nodiscard]] cvt::DrivetrainParams cvt_drivetrain() const override {
    return inner_.cvt_drivetrain();
  }
  [[nodiscard]] BackendStatus status() const override { return inner_.status(); }
  [[nodiscard]] const char* name() const noexcept override { return "gapped_cvt_sim"; }
  [[nodiscard]] double crank_rad_s(std::size_t tick) const noexcept { return crank_rad_s_[tick]; }

 private:
  CvtSimBackend inner_;
  std::size_t gap_from_;
  std::size_t gap_to_;
  std::atomic<std::size_t> ticks_{0};
  std::array<double, kMaxTicks> crank_rad_s_{};
};

TEST_P(CvtLoopTest, AfterAMeasurementGapTheStrategyResumesFromTheBikeAsItIs) {
  // GIVEN the cadence law building the cadence up at speed (the rider pedalling) WHEN the measurements drop out for 100 ms at t = 3 s THEN the safe mode stops the crank, and after the frames return the estimator restarts and the law builds the cadence up again from rest instead of snapping back to the cadence it had before the gap
  cvt::Scenario s = scenario(cvt::scenarios::stop_pedalling_at_speed(), 4.0);
  s.program.segments[1].start_s = 10.0;  // the rider keeps pedalling through the ride
  constexpr std::size_t kGapFrom = 3000;
  constexpr std::size_t kGapTo = 3100;
  GappedCvtBackend backend(s, kGapFrom, kGapTo);
  cvt::CadenceControlParams law;
  law.drivetrain = backend.cvt_drivetrain();
  auto loop = make(backend, std::make_unique<CadenceCvtStrategy>(law, GetParam()));
  loop->start();
  const auto records = run_until(*loop, 3600);
  ASSERT_GE(records.size(), 3600u);
  // Before the gap the crank turns (the law is still in its 2 s build-up after the cold start
  // at speed: about 2 rad/s at 3 s).
  double before = 1e9;
  for (std::size_t i = kGapFrom - 100; i < kGapFrom; ++i)
    before = std::min(before, backend.crank_rad_s(i));
  ASSERT_GT(before, 0.2 * law.omega_opt_rad_s);
  // The gap's safe mode (electronic freewheel) brings the crank to rest; after the frames return
  // the limiter holds safe mode kCvtSettleTicks (100) more ticks while the filter re-converges,
  // re-seeding the law each tick. From rest the law's build-up, (omega_opt C_v(v_fix)) / 2 s
  // = 1.83 rad/s^2 at the crank, reaches about 0.55 rad/s in the 0.3 s after the settling. A law
  // resuming from its stale state would instead drive the crank back to its pre-gap cadence at
  // the limiter's MG1 slew (3979 rad/s^2 at MG1: tens of ms). Three quarters of the pre-gap
  // cadence separates the two with room for the chain freeplay.
  double after = 0.0;
  for (std::size_t i = kGapTo + 150; i < kGapTo + 400; ++i)
    after = std::max(after, std::fabs(backend.crank_rad_s(i)));
  EXPECT_LT(after, 0.75 * before);
  EXPECT_EQ(loop->status().strategy_faults, 0u) << "a gap is not the strategy's fault";
  std::printf(
      "gap: crank >= %.2f rad/s before, at most %.2f rad/s in the 250 ms after the "
      "settling\n",
      before, after);
}

TEST_P(CvtLoopTest, GarbageMeasurementsNeverReachTheMotorsAsNaNOrUnbounded) {
  // GIVEN measurements cycling through NaN, ±inf, ±1e300 and 1e9 on every channel and in dt WHEN 1000 ticks run THEN every command written is finite and within the limiter's bounds, and every telemetry value is finite
  test::GarbageCvtBackend backend;
  auto loop = make(backend, std::make_unique<ScriptedCvtStrategy>("a", 100.0, 20.0, GetParam()));
  loop->start();
  const auto records = run_until(*loop, 1000);
  EXPECT_FALSE(backend.non_finite.load());
  const cvt::CvtLimiterParams p{};
  // Bounds of the limiter's output (limiter.hpp) plus one Q12_19 / Q8_23 LSB of rounding.
  EXPECT_LE(backend.max_abs_mg1.load(), p.mg1_max_speed_rad_s + 2e-6);
  EXPECT_LE(backend.max_abs_mg2.load(), p.mg2_max_torque_nm + 2e-7);
  for (const TelemetryRecord& r : records) {
    ASSERT_TRUE(std::isfinite(r.est_cyclist_torque_nm) && std::isfinite(r.est_bike_speed_mps) &&
                std::isfinite(r.est_gradient_rad) && std::isfinite(r.cadence_rad_s))
        << "cycle " << r.cycle;
  }
}

TEST_P(CvtLoopTest, StrategiesOfTheOtherDrivetrainAreRefused) {
  // GIVEN a CVT loop and a torque loop WHEN each is offered (or constructed with) a strategy of the other drivetrain THEN offer() hands it back and the constructor throws naming both drivetrains
  CvtSimBackend cvt_backend(scenario(cvt::scenarios::uphill_constant()), false);
  auto cvt_loop =
      make(cvt_backend, std::make_unique<ScriptedCvtStrategy>("a", 0.0, 1.0, GetParam()));
  EXPECT_NE(cvt_loop->offer(std::make_unique<test::ScriptedStrategy>("t", 5.0, GetParam())),
            nullptr);
  EXPECT_FALSE(cvt_loop->swap_pending());

  test::FakeBackend torque_backend;
  ControlLoop torque_loop(test::test_loop_config(kPeriodUs, GetParam()), torque_backend,
                          std::make_unique<test::ScriptedStrategy>("t", 5.0, GetParam()),
                          std::make_unique<test::ScriptedStrategy>("zero", 0.0, GetParam()));
  EXPECT_EQ(torque_loop.drivetrain(), Drivetrain::kTorque);
  EXPECT_NE(torque_loop.offer(std::make_unique<ScriptedCvtStrategy>("c", 0.0, 1.0, GetParam())),
            nullptr);
  EXPECT_FALSE(torque_loop.swap_pending());

  try {
    ControlLoop bad(test::test_loop_config(kPeriodUs, GetParam()), cvt_backend,
                    std::make_unique<test::ScriptedStrategy>("t", 5.0, GetParam()),
                    std::make_unique<CvtSafeStrategy>(GetParam()));
    ADD_FAILURE() << "a torque strategy on a CVT backend was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("torque drivetrain"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cvt"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ControlLoop(test::test_loop_config(kPeriodUs, GetParam()), torque_backend, nullptr,
                           std::make_unique<CvtSafeStrategy>(GetParam())),
               std::invalid_argument);
}

// A recorded CVT ride: the same measurement on the same cycle whatever the loop commands, so
// that a float and a fixed loop see identical inputs.
class RecordedCvtBackend final : public Backend {
 public:
  explicit RecordedCvtBackend(std::vector<cvt::Measurement> stream) : stream_(std::move(stream)) {}
  void read(BackendFrame& frame) noexcept override { frame.valid = false; }
  void write(double) noexcept override {}
  void read_cvt(CvtFrame& frame) noexcept override {
    const std::size_t i = reads_++;
    frame.valid = i < stream_.size();
    if (frame.valid) frame.measurement = stream_[i];
  }
  [[nodiscard]] Drivetrain drivetrain() const noexcept override { return Drivetrain::kCvt; }
  [[nodiscard]] BackendStatus status() const override { return {true, false, 0, "recorded"}; }
  [[nodiscard]] const char* name() const noexcept override { return "recorded_cvt"; }

 private:
  std::vector<cvt::Measurement> stream_;
  std::size_t reads_ = 0;
};

// uphill_constant ridden by the float cadence law on the float EKF, every measurement quantised
// to the fixed core's Q words and back (so the float loop sees what the fixed loop sees).
std::vector<cvt::Measurement> record_uphill(std::size_t ticks) {
  const cvt::Scenario sc = scenario(cvt::scenarios::uphill_constant());
  cvt::Simulator sim(sc);
  cvt::EkfConfig ekf_config;
  ekf_config.drivetrain = sc.drivetrain;
  cvt::Ekf ekf(ekf_config);
  cvt::CadenceControlParams law_params;
  law_params.drivetrain = sc.drivetrain;
  cvt::CadenceController law(law_params);
  std::vector<cvt::Measurement> out;
  cvt::Measurement m = sim.initial_measurement();
  for (std::size_t i = 0; i < ticks; ++i) {
    const fixed::host::FixedEkfInput q = fixed::host::to_fixed_ekf_input(m);
    cvt::Measurement d;
    d.crank_angle_rad = q.m.crank_angle.to_radians();
    d.mg1_angle_rad = q.m.mg1_angle.to_radians();
    d.mg1_speed_rad_s = q.m.mg1_speed_rad_s.to_double();
    d.mg1_torque_nm = q.m.mg1_torque_nm.to_double();
    d.mg2_torque_nm = q.m.mg2_torque_nm.to_double();
    d.mg2_valid = q.m.mg2_valid;
    d.dt_s = q.m.dt_s.to_double();
    out.push_back(d);
    m = sim.step(law.step(ekf.step(m))).measurement;
  }
  return out;
}

class CvtLoopEquivalenceTest : public ::testing::Test {};

TEST_F(CvtLoopEquivalenceTest, FloatAndFixedLoopsAgreeWithinTheFormatBoundsOnARecordedRide) {
  // GIVEN one recorded 1.5 s climb fed to a float and a fixed CVT loop with the same constant strategy (MG1 50 rad/s, MG2 8 N·m) WHEN both run THEN on every cycle the estimator modes and validity are identical and the estimate and the commands written differ by no more than the bounds derived from the Q formats below
  constexpr std::size_t kTicks = 1500;
  const std::vector<cvt::Measurement> stream = record_uphill(kTicks);
  std::vector<TelemetryRecord> runs[2];
  for (const Numeric numeric : {Numeric::kFloat, Numeric::kFixed}) {
    RecordedCvtBackend backend(stream);
    ControlLoop loop(test::test_loop_config(kPeriodUs, numeric), backend,
                     std::make_unique<ScriptedCvtStrategy>("c", 50.0, 8.0, numeric),
                     std::make_unique<CvtSafeStrategy>(numeric));
    loop.start();
    auto& records = runs[numeric == Numeric::kFixed ? 1 : 0];
    ASSERT_TRUE(test::wait_for(
        [&] {
          test::drain(loop.telemetry(), records);
          return loop.cycles() >= kTicks;
        },
        std::chrono::seconds(30)));
    loop.stop();
    ASSERT_GE(records.size(), kTicks);
  }
  // Tolerances (docs/daemon.md "CVT drivetrain", derivation):
  // - estimator: the fixed EKF's equivalence bounds on identical inputs (docs/cvt-estimator.md
  //   "Equivalence tolerance"): omega_carrier 1e-5 rad/s -> bike speed x r = 0.35 m: 3.5e-6
  //   m/s, + 1/2 LSB of the Q8_23 output (6e-8): 4e-6 m/s; alpha_eq 1e-6 rad + 1/2 LSB Q2_29
  //   (9.3e-10): 1.001e-6 rad. Rider torque T = T_off + T_max (0.5 sin(2 theta_crank + phi) +
  //   0.5): 1e-3 + 1e-3 + T_max/2 (2 d theta_crank + d phi), d theta_crank = ((1 + rho) 1e-4 +
  //   rho 1e-4) / K_rc = 4.2e-4 rad, T_max <= 100 N·m: 0.045 N·m. The re-quantised angle may
  //   differ by one binary-angle LSB (1.5e-9 rad), far below these.
  // - MG2: the request is constant (8 N·m, exact in Q8_23); the limiter's power bound P / |w|
  //   moves by P dw / w^2 <= 250 x 1e-5 / 5^2 = 1e-4 N·m at w >= 5 rad/s (the climb stays above
  //   12 km/h / 0.35 m ~ 9.5 rad/s nearly), plus the limiter's own format bound (docs/cvt-
  //   control.md: 40 dfade + 2 2^-24 ~ 1e-5 N·m): 1.1e-4, rounded up to 2e-4 N·m.
  // - MG1: the 0 -> 50 rad/s slew takes ceil(50 / 3.98) = 13 ticks, each adding one 2^-20
  //   step rounding (docs/cvt-control.md: e <- e + 2^-20), from 2 2^-20 + 100 2^-27: 1.6e-5,
  //   rounded up to 2e-5 rad/s.
  constexpr double kSpeedTolMps = 4e-6;
  constexpr double kGradientTolRad = 1.001e-6;
  constexpr double kTorqueTolNm = 0.045;
  constexpr double kMg2TolNm = 2e-4;
  constexpr double kMg1TolRadS = 2e-5;
  double worst_speed = 0.0, worst_torque = 0.0, worst_mg2 = 0.0, worst_mg1 = 0.0;
  for (std::size_t i = 0; i < kTicks; ++i) {
    const TelemetryRecord& f = runs[0][i];
    const TelemetryRecord& q = runs[1][i];
    ASSERT_EQ(f.cycle, i);
    ASSERT_EQ(q.cycle, i);
    ASSERT_EQ(f.est_mode, q.est_mode) << "cycle " << i;
    ASSERT_EQ(f.est_valid, q.est_valid) << "cycle " << i;
    ASSERT_EQ(f.limiter_state, q.limiter_state) << "cycle " << i;
    EXPECT_NEAR(f.est_bike_speed_mps, q.est_bike_speed_mps, kSpeedTolMps) << "cycle " << i;
    EXPECT_NEAR(f.est_gradient_rad, q.est_gradient_rad, kGradientTolRad) << "cycle " << i;
    EXPECT_NEAR(f.est_cyclist_torque_nm, q.est_cyclist_torque_nm, kTorqueTolNm) << "cycle " << i;
    EXPECT_NEAR(f.cvt_mg2_torque_nm, q.cvt_mg2_torque_nm, kMg2TolNm) << "cycle " << i;
    EXPECT_NEAR(f.cvt_mg1_speed_target_rad_s, q.cvt_mg1_speed_target_rad_s, kMg1TolRadS)
        << "cycle " << i;
    worst_speed = std::max(worst_speed, std::fabs(f.est_bike_speed_mps - q.est_bike_speed_mps));
    worst_torque =
        std::max(worst_torque, std::fabs(f.est_cyclist_torque_nm - q.est_cyclist_torque_nm));
    worst_mg2 = std::max(worst_mg2, std::fabs(f.cvt_mg2_torque_nm - q.cvt_mg2_torque_nm));
    worst_mg1 =
        std::max(worst_mg1, std::fabs(f.cvt_mg1_speed_target_rad_s - q.cvt_mg1_speed_target_rad_s));
  }
  EXPECT_GT(runs[0][kTicks - 1].cvt_mg2_torque_nm, 1.0) << "support flowed: MG2 was compared";
  std::printf(
      "[ cvt equivalence ] worst |d v| %.3g m/s, |d T_cyc| %.3g N·m, |d MG2| %.3g N·m, "
      "|d MG1| %.3g rad/s\n",
      worst_speed, worst_torque, worst_mg2, worst_mg1);
}

std::string misbehaviour_name(CvtMisbehaviour m) {
  switch (m) {
    case CvtMisbehaviour::kNone:
      return "none";
    case CvtMisbehaviour::kFault:
      return "fault";
    case CvtMisbehaviour::kNaN:
      return "nan";
    case CvtMisbehaviour::kInfinity:
      return "inf";
    case CvtMisbehaviour::kOutOfRange:
      return "out_of_range";
  }
  return "unknown";
}

INSTANTIATE_TEST_SUITE_P(Numerics, CvtLoopTest, ::testing::Values(Numeric::kFloat, Numeric::kFixed),
                         [](const auto& param_info) {
                           return std::string(to_string(param_info.param));
                         });

INSTANTIATE_TEST_SUITE_P(
    Misbehaviours, CvtContainmentTest,
    ::testing::Combine(::testing::Values(Numeric::kFloat, Numeric::kFixed),
                       ::testing::Values(CvtMisbehaviour::kFault, CvtMisbehaviour::kNaN,
                                         CvtMisbehaviour::kInfinity, CvtMisbehaviour::kOutOfRange)),
    [](const auto& param_info) {
      return std::string(to_string(std::get<0>(param_info.param))) + "_" +
             misbehaviour_name(std::get<1>(param_info.param));
    });

}  // namespace
}  // namespace ebike::assistd
