// NMT, Ho et al. sec. 4.1: no motor torque.
#include <gtest/gtest.h>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class NmtTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::Nmt law_{params_};
};

// GIVEN any ride WHEN stepped THEN the output is always zero
TEST_F(NmtTest, AlwaysZero) {
  for (const auto& in : make_mixed_ride()) ASSERT_EQ(law_.step(in).motor_torque_nm, 0.0);
}

// GIVEN a hand-over from 30 N·m WHEN stepped THEN it ramps down to zero in 0.2 s instead of dropping
TEST_F(NmtTest, HandOverRampsDown) {
  FSeed seed{};
  seed.last_command.motor_torque_nm = 30.0;
  law_.reset(seed);
  EXPECT_NEAR(law_.step(input(0, 0, 0)).motor_torque_nm, 30.0 * (1.0 - 5.0e-3), 1e-9);
  for (int k = 0; k < 200; ++k) law_.step(input(0, 0, 0));
  EXPECT_EQ(law_.step(input(0, 0, 0)).motor_torque_nm, 0.0);
}

// GIVEN the fixed twin WHEN run on the same ride THEN it is exactly zero too
TEST_F(NmtTest, FixedTwinSpotCheck) {
  EXPECT_EQ((max_twin_difference<Pair<flt::Nmt, fixed::Nmt>>(round_trip(params_), params_,
                                                             make_mixed_ride())),
            0.0);
}

}  // namespace
}  // namespace ebike::law_test
