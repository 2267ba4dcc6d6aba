// Power assist: P_motor = factor[level] × P_rider, T_M = P_motor / ω_wheel (hub motor).
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class PowerAssistTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::PowerAssist law_{params_};
};

// GIVEN 10 N·m at 6 rad/s and 5 m/s WHEN at each level THEN T_M × ω_wheel = factor × P_rider
TEST_F(PowerAssistTest, MotorPowerIsFactorTimesRiderPower) {
  for (std::uint8_t level = 1; level <= 5; ++level) {
    const double t_m = law_.step(input(10.0, 1.0, 6.0, 5.0, level)).motor_torque_nm;
    const double p_motor = t_m * 5.0 / 0.35;
    EXPECT_NEAR(p_motor, params_.power_factor[level] * 60.0, 1e-9) << int{level};
  }
}

// GIVEN a standing start (0 m/s) WHEN pedalling THEN ω_wheel is bounded at 1 m/s / R_w: finite, clamped
TEST_F(PowerAssistTest, BoundedAtLowSpeed) {
  const double t_m = law_.step(input(10.0, 1.0, 2.0, 0.0, 2)).motor_torque_nm;
  EXPECT_NEAR(t_m, 1.0 * 20.0 / (1.0 / 0.35), 1e-12);
  EXPECT_EQ(law_.step(input(60.0, 1.0, 8.0, 0.0, 5)).motor_torque_nm, 45.0);
}

// GIVEN a strong rider at level 5 WHEN the motor power would exceed 250 W THEN it is capped at rated power
TEST_F(PowerAssistTest, CappedAtRatedPower) {
  const double t_m = law_.step(input(40.0, 1.0, 8.0, 8.0, 5)).motor_torque_nm;
  EXPECT_NEAR(t_m * 8.0 / 0.35, 250.0, 1e-9);
}

// GIVEN no cadence or backwards WHEN torque applied THEN no rider power, no assist
TEST_F(PowerAssistTest, NoPowerNoAssist) {
  EXPECT_EQ(law_.step(input(30.0, 1.0, 0.0)).motor_torque_nm, 0.0);
  EXPECT_EQ(law_.step(input(30.0, 1.0, -4.0)).motor_torque_nm, 0.0);
}

// GIVEN the fixed twin on the read-back params WHEN run on the same ride THEN within 5e-5 N·m (Q16_15 power)
TEST_F(PowerAssistTest, FixedTwinSpotCheck) {
  const auto rt = fixed::host::to_double(fixed::host::to_fixed(params_));
  EXPECT_LE((max_twin_difference<Pair<flt::PowerAssist, fixed::PowerAssist>>(rt, params_,
                                                                             make_mixed_ride())),
            5e-5);
}

}  // namespace
}  // namespace ebike::law_test
