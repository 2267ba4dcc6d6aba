#include "ebike/sim/rider.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace ebike::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

class RiderTest : public ::testing::Test {
 protected:
  template <class F>
  static double mean_over_turn(F f) {
    const int n = 100000;
    double sum = 0.0;
    for (int i = 0; i < n; ++i) sum += f(2.0 * kPi * (static_cast<double>(i) + 0.5) / n);
    return sum / n;
  }
};

TEST_F(RiderTest, HoRectifiedSineHasTheRequestedMean) {
  // GIVEN Ho's rectified sine at 30 N·m WHEN averaged over a turn THEN the mean is 30 N·m and the peak 30·π/2 at 90°
  EXPECT_NEAR(mean_over_turn([](double th) { return ho_rectified_sine_nm(30.0, th); }), 30.0, 1e-6);
  EXPECT_NEAR(ho_rectified_sine_nm(30.0, 0.5 * kPi), 30.0 * kPi / 2.0, 1e-12);
  EXPECT_NEAR(ho_rectified_sine_nm(30.0, 0.0), 0.0, 1e-12);
}

TEST_F(RiderTest, WilbertsSineShape) {
  // GIVEN Wilberts' shape at 20 N·m WHEN evaluated THEN mean 20, 26 % at dead centre, 174 % at 90°
  EXPECT_NEAR(mean_over_turn([](double th) { return wilberts_sine_nm(20.0, th); }), 20.0, 1e-6);
  EXPECT_NEAR(wilberts_sine_nm(20.0, 0.0), 0.26 * 20.0, 1e-12);
  EXPECT_NEAR(wilberts_sine_nm(20.0, 0.5 * kPi), 1.74 * 20.0, 1e-12);
}

TEST_F(RiderTest, FanRiderIsPowerLimited) {
  // GIVEN Fan's generator at 6 rad/s cadence WHEN flat or uphill THEN mean torque × cadence = 37.3 W or 74.6 W
  RiderParams p;
  p.model = RiderModel::FanPowerLimited;
  p.cadence_mode = CadenceMode::Fixed;
  p.cadence_rad_s = 6.0;
  Rider rider(p);
  RiderContext ctx;
  rider.update(ctx, 1e-3);
  EXPECT_NEAR(rider.mean_torque_nm() * rider.cadence_rad_s(), 37.3, 1e-9);
  ctx.slope_rad = 3.0 * kPi / 180.0;
  rider.update(ctx, 1e-3);
  EXPECT_NEAR(rider.mean_torque_nm() * rider.cadence_rad_s(), 74.6, 1e-9);
}

TEST_F(RiderTest, GearedCadenceFollowsTheWheel) {
  // GIVEN a geared rider WHEN the pedal wheel turns at 15.88 rad/s through 14/44 THEN the crank turns at 15.88·14/44
  RiderParams p;
  p.cadence_mode = CadenceMode::Geared;
  Rider rider(p);
  RiderContext ctx;
  ctx.pedal_wheel_speed_rad_s = 15.88;
  ctx.crank_to_wheel_torque_ratio = 14.0 / 44.0;
  rider.update(ctx, 1e-3);
  EXPECT_NEAR(rider.cadence_rad_s(), 15.88 * 14.0 / 44.0, 1e-12);
}

TEST_F(RiderTest, SuddenStopZeroesTorqueAndCadence) {
  // GIVEN a pedalling rider WHEN pedalling stops THEN torque and cadence are 0 and the crank stays put
  Rider rider(RiderParams{});
  RiderContext ctx;
  rider.update(ctx, 1e-3);
  ASSERT_GT(rider.torque_nm(), 0.0);
  ctx.pedalling = false;
  rider.advance(ctx, 1e-3);
  const double angle = rider.crank_angle_rad();
  rider.advance(ctx, 1e-3);
  EXPECT_EQ(rider.torque_nm(), 0.0);
  EXPECT_EQ(rider.cadence_rad_s(), 0.0);
  EXPECT_EQ(rider.crank_angle_rad(), angle);
}

TEST_F(RiderTest, BackwardPedallingTurnsTheCrankBackWithoutTorque) {
  // GIVEN a rider back-pedalling WHEN time passes THEN cadence < 0, torque 0 and the crank angle decreases
  Rider rider(RiderParams{});
  RiderContext ctx;
  ctx.backpedal = true;
  rider.update(ctx, 1e-3);
  const double before = rider.crank_angle_unwrapped_rad();
  for (int i = 0; i < 100; ++i) rider.advance(ctx, 1e-3);
  EXPECT_LT(rider.cadence_rad_s(), 0.0);
  EXPECT_EQ(rider.torque_nm(), 0.0);
  EXPECT_LT(rider.crank_angle_unwrapped_rad(), before);
}

TEST_F(RiderTest, CrankAngleWrapsToZeroTwoPi) {
  // GIVEN a fixed 30 cpm rider WHEN it pedals 2.5 s THEN the crank made 1.25 turns and reads π/2 + start, wrapped
  RiderParams p;
  p.initial_crank_angle_rad = 0.0;
  Rider rider(p);
  RiderContext ctx;
  rider.update(ctx, 1e-3);
  for (int i = 0; i < 2500; ++i) rider.advance(ctx, 1e-3);
  EXPECT_NEAR(rider.crank_angle_rad(), 0.5 * kPi, 1e-6);
  EXPECT_GE(wrap_angle_rad(-1e-18), 0.0);
  EXPECT_LT(wrap_angle_rad(-1e-18), 2.0 * kPi);
}

TEST_F(RiderTest, HoldSpeedRiderPushesHarderWhenSlow) {
  // GIVEN a speed-holding rider WHEN below and then above the target THEN the mean torque rises, then falls to 0
  RiderParams p;
  p.model = RiderModel::HoldSpeed;
  Rider rider(p);
  RiderContext ctx;
  ctx.speed_mps = 2.0;
  rider.update(ctx, 1e-3);
  const double slow = rider.mean_torque_nm();
  EXPECT_GT(slow, 0.0);
  ctx.speed_mps = 10.0;
  rider.update(ctx, 1e-3);
  EXPECT_LT(rider.mean_torque_nm(), slow);
  EXPECT_GE(rider.mean_torque_nm(), 0.0);
}

}  // namespace
}  // namespace ebike::sim
