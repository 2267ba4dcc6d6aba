// Walk assist: a fixed torque while the walk button is held.
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class WalkAssistTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::WalkAssist law_{params_};
};

// GIVEN walk held and no pedalling WHEN stepped THEN the walk torque; released THEN zero
TEST_F(WalkAssistTest, OnlyWhileHeld) {
  auto in = input(0.0, 1.0, 0.0, 1.0, 1);
  in.walk = true;
  EXPECT_EQ(law_.step(in).motor_torque_nm, 10.0);
  in.walk = false;
  EXPECT_EQ(law_.step(in).motor_torque_nm, 0.0);
  in = input(40.0, 1.0, 6.0);  // pedalling without the button: nothing
  EXPECT_EQ(law_.step(in).motor_torque_nm, 0.0);
}

// GIVEN walk held at level 0 WHEN stepped THEN off
TEST_F(WalkAssistTest, LevelZeroOff) {
  auto in = input(0.0, 1.0, 0.0, 1.0, 0);
  in.walk = true;
  EXPECT_EQ(law_.step(in).motor_torque_nm, 0.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it agrees exactly (10 is exact in Q8_23)
TEST_F(WalkAssistTest, FixedTwinSpotCheck) {
  EXPECT_EQ((max_twin_difference<Pair<flt::WalkAssist, fixed::WalkAssist>>(
                round_trip(params_), params_, make_mixed_ride())),
            0.0);
}

}  // namespace
}  // namespace ebike::law_test
