// Torque assist: T_M = factor[level] × T_pdl × drivetrain_ratio.
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class TorqueAssistTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::TorqueAssist law_{params_};
};

// GIVEN 15 N·m WHEN at each level THEN T_M = factor × 15 × 0.82, increasing with the level
TEST_F(TorqueAssistTest, FactorTimesPedalTorqueTimesDrivetrain) {
  double last = 0.0;
  for (std::uint8_t level = 1; level <= 5; ++level) {
    const double t_m = law_.step(input(15.0, 1.0, 6.0, 5.0, level)).motor_torque_nm;
    EXPECT_NEAR(t_m, params_.torque_factor[level] * 15.0 * 0.82, 1e-12);
    EXPECT_GT(t_m, last);
    last = t_m;
  }
}

// GIVEN a large pedal torque at level 5 WHEN stepped THEN clamped to rated; negative torque gives 0
TEST_F(TorqueAssistTest, ClampedToRange) {
  EXPECT_EQ(law_.step(input(100.0, 1.0, 6.0, 5.0, 5)).motor_torque_nm, 45.0);
  EXPECT_EQ(law_.step(input(-20.0, 1.0, 6.0, 5.0, 5)).motor_torque_nm, 0.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it agrees within 1e-6 N·m
TEST_F(TorqueAssistTest, FixedTwinSpotCheck) {
  EXPECT_LE((max_twin_difference<Pair<flt::TorqueAssist, fixed::TorqueAssist>>(
                round_trip(params_), params_, make_mixed_ride())),
            1e-6);
}

}  // namespace
}  // namespace ebike::law_test
