// eMTB: progressive assist, gain = min(sensitivity × T_pdl, max gain), T_M = gain × T_pdl × drivetrain.
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class EmtbAssistTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::EmtbAssist law_{params_};
};

// GIVEN the pedal torque doubled WHEN below the gain bound THEN the output quadruples (quadratic)
TEST_F(EmtbAssistTest, QuadraticInPedalTorque) {
  const double a = law_.step(input(10.0, 1.0, 6.0, 5.0, 2)).motor_torque_nm;
  const double b = law_.step(input(20.0, 1.0, 6.0, 5.0, 2)).motor_torque_nm;
  EXPECT_NEAR(a, 0.035 * 10.0 * 10.0 * 0.82, 1e-12);
  EXPECT_NEAR(b, 4.0 * a, 1e-12);
}

// GIVEN the same pedal torque WHEN the level rises THEN the sensitivity, hence the output, rises
TEST_F(EmtbAssistTest, LevelSensitivity) {
  double last = 0.0;
  for (std::uint8_t level = 1; level <= 5; ++level) {
    const double t = law_.step(input(12.0, 1.0, 6.0, 5.0, level)).motor_torque_nm;
    EXPECT_GT(t, last);
    last = t;
  }
}

// GIVEN a high sensitivity WHEN the gain would exceed 4 THEN it is bounded: T_M = 4 × T × 0.82
TEST_F(EmtbAssistTest, GainBounded) {
  params_.emtb_sensitivity_per_nm[5] = 1.0;
  flt::EmtbAssist law{params_};
  EXPECT_NEAR(law.step(input(10.0, 1.0, 6.0, 5.0, 5)).motor_torque_nm, 4.0 * 10.0 * 0.82, 1e-12);
  EXPECT_EQ(law.step(input(100.0, 1.0, 6.0, 5.0, 5)).motor_torque_nm, 45.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it agrees within 1e-5 N·m
TEST_F(EmtbAssistTest, FixedTwinSpotCheck) {
  EXPECT_LE((max_twin_difference<Pair<flt::EmtbAssist, fixed::EmtbAssist>>(
                round_trip(params_), params_, make_mixed_ride())),
            1e-5);
}

}  // namespace
}  // namespace ebike::law_test
