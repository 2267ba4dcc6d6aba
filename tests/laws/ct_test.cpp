// CT, Ho et al. sec. 4.2: constant rated torque while pedalling forward.
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class CtTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::Ct law_{params_};
};

// GIVEN pedalling forward above the threshold WHEN the pedal torque varies THEN the output is 45 N·m
TEST_F(CtTest, ConstantWhilePedalling) {
  for (double t : {0.0, 10.0, 47.0})
    EXPECT_EQ(law_.step(input(t, 1.0, 3.14)).motor_torque_nm, 45.0);
}

// GIVEN cadence at or below 1 rad/s, or backwards WHEN stepped THEN no assist
TEST_F(CtTest, ZeroWhenNotPedallingForward) {
  EXPECT_EQ(law_.step(input(30.0, 1.0, 0.0)).motor_torque_nm, 0.0);
  EXPECT_EQ(law_.step(input(30.0, 1.0, 1.0)).motor_torque_nm, 0.0);
  EXPECT_EQ(law_.step(input(30.0, 1.0, -5.0)).motor_torque_nm, 0.0);
}

// GIVEN a CT torque above rated WHEN pedalling THEN clamped to rated
TEST_F(CtTest, ClampedToRated) {
  params_.ct_torque_nm = 60.0;
  flt::Ct law{params_};
  EXPECT_EQ(law.step(input(30.0, 1.0, 5.0)).motor_torque_nm, 45.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it agrees exactly (45 is exact in Q8_23)
TEST_F(CtTest, FixedTwinSpotCheck) {
  EXPECT_EQ((max_twin_difference<Pair<flt::Ct, fixed::Ct>>(round_trip(params_), params_,
                                                           make_mixed_ride())),
            0.0);
}

}  // namespace
}  // namespace ebike::law_test
