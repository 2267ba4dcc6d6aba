// Cadence assist (bbs-fw PAS): fraction[level] × rated torque while cadence > threshold.
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class CadenceAssistTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::CadenceAssist law_{params_};
};

// GIVEN cadence above 1 rad/s and no pedal torque WHEN at each level THEN fraction × 45 N·m
TEST_F(CadenceAssistTest, LevelTorqueAboveThreshold) {
  for (std::uint8_t level = 1; level <= 5; ++level) {
    EXPECT_NEAR(law_.step(input(0.0, 1.0, 4.0, 5.0, level)).motor_torque_nm,
                params_.cadence_torque_fraction[level] * 45.0, 1e-12);
  }
}

// GIVEN cadence at or below the threshold, or backwards WHEN stepped THEN no assist
TEST_F(CadenceAssistTest, ZeroBelowThreshold) {
  EXPECT_EQ(law_.step(input(30.0, 1.0, 1.0)).motor_torque_nm, 0.0);
  EXPECT_EQ(law_.step(input(30.0, 1.0, -4.0)).motor_torque_nm, 0.0);
  EXPECT_GT(law_.step(input(30.0, 1.0, 1.01)).motor_torque_nm, 0.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it agrees within 1e-5 N·m (fraction rounding × 45)
TEST_F(CadenceAssistTest, FixedTwinSpotCheck) {
  EXPECT_LE((max_twin_difference<Pair<flt::CadenceAssist, fixed::CadenceAssist>>(
                round_trip(params_), params_, make_mixed_ride())),
            1e-5);
}

}  // namespace
}  // namespace ebike::law_test
