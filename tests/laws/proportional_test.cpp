// Proportional assist, Fan ch. 1: motor = ratio × rider at the wheel (1:1 commercial default).
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class ProportionalTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
};

// GIVEN 1:1 WHEN the rider pushes 20 N·m THEN the motor gives the rider's wheel torque, 20 × 0.82
TEST_F(ProportionalTest, OneToOneEqualsRiderWheelTorque) {
  flt::Proportional law{params_};
  EXPECT_NEAR(law.step(input(20.0, 1.0, 6.0)).motor_torque_nm, 20.0 * 0.82, 1e-12);
}

// GIVEN 1:1 WHEN the wheel turns at crank speed / 0.82 THEN motor power equals rider power
TEST_F(ProportionalTest, OneToOneEqualsRiderPower) {
  flt::Proportional law{params_};
  const double cadence = 6.0;
  const double wheel_rad_s = cadence / params_.drivetrain_ratio;
  const double t_m = law.step(input(20.0, 1.0, cadence)).motor_torque_nm;
  EXPECT_NEAR(t_m * wheel_rad_s, 20.0 * cadence, 1e-9);
}

// GIVEN a configured ratio of 2 WHEN stepped THEN twice the 1:1 output, clamped to rated
TEST_F(ProportionalTest, ConfigurableRatio) {
  params_.proportional_ratio = 2.0;
  flt::Proportional law{params_};
  EXPECT_NEAR(law.step(input(20.0, 1.0, 6.0)).motor_torque_nm, 2.0 * 20.0 * 0.82, 1e-12);
  EXPECT_EQ(law.step(input(100.0, 1.0, 6.0)).motor_torque_nm, 45.0);
  EXPECT_EQ(law.step(input(20.0, 1.0, -6.0)).motor_torque_nm, 0.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it agrees within 1e-6 N·m
TEST_F(ProportionalTest, FixedTwinSpotCheck) {
  EXPECT_LE((max_twin_difference<Pair<flt::Proportional, fixed::Proportional>>(
                round_trip(params_), params_, make_mixed_ride())),
            1e-6);
}

}  // namespace
}  // namespace ebike::law_test
