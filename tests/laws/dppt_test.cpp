// DPPT, Ho et al. eqs (15)-(16): the SPPT command on the pedal torque 90° of crank angle earlier.
#include <gtest/gtest.h>

#include <cmath>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

class DpptTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
  flt::Dppt law_{params_};
  // A torque that is constant within each crank bin, different from bin to bin.
  static double torque_of_bin(int bin) { return 10.0 + static_cast<double>((bin * 7) % 31); }
  static double mid_of_bin(int bin) { return (static_cast<double>(bin) + 0.5) * kBinRad; }
};

// GIVEN a start from rest at 0° WHEN pedalling forward THEN no assist before a quarter turn, assist after
TEST_F(DpptTest, NoAssistDuringFirstQuarterTurn) {
  double angle = 0.0;
  int first_on_bin = -1;
  for (int k = 0; k < 1000; ++k) {
    const double out = law_.step(input(30.0, angle, 6.0)).motor_torque_nm;
    if (out > 0.0 && first_on_bin < 0) first_on_bin = static_cast<int>(angle / kBinRad);
    if (angle < kPi / 2.0 - kBinRad) {
      EXPECT_EQ(out, 0.0) << angle;
    }
    angle += 6.0e-3;
  }
  EXPECT_EQ(first_on_bin, 32);  // 90° = 32 bins of 2.8125°
}

// GIVEN a torque pattern by crank bin WHEN pedalling THEN T_M = 45 × T(bin − 32) / peak exactly
TEST_F(DpptTest, OutputIsTorqueSeenNinetyDegreesEarlier) {
  for (int turn = 0; turn < 2; ++turn)
    for (int b = 0; b < 128; ++b) law_.step(input(torque_of_bin(b), mid_of_bin(b), 6.0));
  const double peak = law_.peak_nm();
  EXPECT_DOUBLE_EQ(peak, 40.0);  // max of 10 + (7b mod 31)
  for (int b = 0; b < 128; ++b) {
    const double out = law_.step(input(torque_of_bin(b), mid_of_bin(b), 6.0)).motor_torque_nm;
    EXPECT_DOUBLE_EQ(out, 45.0 * torque_of_bin((b + 128 - 32) % 128) / peak) << b;
  }
}

// GIVEN the same crank trajectory sampled at 1 kHz and at 200 Hz WHEN compared at the same angles THEN the outputs are equal (angle, not time)
TEST_F(DpptTest, DelayIsByCrankAngleNotTime) {
  flt::Dppt slow{params_};
  auto torque = [](double a) { return 47.0 * std::abs(std::sin(a)); };
  double fast_out = 0.0;
  double slow_out = 0.0;
  for (int k = 0; k < 5000; ++k) {
    const double a = 6.0e-3 * k;
    fast_out = law_.step(input(torque(a), std::fmod(a, kTwoPi), 6.0, 5.0, 3, 1e-3)).motor_torque_nm;
    if (k % 5 == 0) {
      slow_out =
          slow.step(input(torque(a), std::fmod(a, kTwoPi), 6.0, 5.0, 3, 5e-3)).motor_torque_nm;
      // The bin a quarter turn back holds its last sample: at most one bin of angle apart.
      EXPECT_NEAR(fast_out, slow_out, 45.0 / 15.0 * 47.0 * kBinRad * 1.01 / 3.0 + 1e-9) << k;
    }
  }
  EXPECT_GT(fast_out + slow_out, 0.0);
}

// GIVEN pedalling WHEN the crank turns backwards THEN no assist, and a new quarter turn is needed after
TEST_F(DpptTest, BackwardPedallingRestartsTheHistory) {
  double angle = 0.0;
  for (int k = 0; k < 2000; ++k, angle += 6e-3)
    law_.step(input(30.0, std::fmod(angle, kTwoPi), 6.0));
  for (int k = 0; k < 200; ++k, angle -= 3e-3) {
    EXPECT_EQ(law_.step(input(30.0, std::fmod(angle, kTwoPi), -3.0)).motor_torque_nm, 0.0);
  }
  EXPECT_EQ(law_.delay_line().travelled_bins(), 0U);
  for (int k = 0; k < 200; ++k, angle += 6e-3) {  // 1.2 rad < a quarter turn
    EXPECT_EQ(law_.step(input(30.0, std::fmod(angle, kTwoPi), 6.0)).motor_torque_nm, 0.0);
  }
  for (int k = 0; k < 200; ++k, angle += 6e-3)
    law_.step(input(30.0, std::fmod(angle, kTwoPi), 6.0));
  EXPECT_GT(law_.step(input(30.0, std::fmod(angle, kTwoPi), 6.0)).motor_torque_nm, 0.0);
}

// GIVEN pedalling WHEN the crank stands still shorter / longer than 0.5 s THEN assist continues / a new start is needed
TEST_F(DpptTest, StandstillTimeoutRestarts) {
  double angle = 0.0;
  for (int k = 0; k < 2000; ++k, angle += 6e-3)
    law_.step(input(30.0, std::fmod(angle, kTwoPi), 6.0));
  const double a = std::fmod(angle, kTwoPi);
  for (int k = 0; k < 400; ++k) law_.step(input(30.0, a, 0.0));
  EXPECT_GT(law_.step(input(30.0, a, 0.0)).motor_torque_nm, 0.0);  // 0.4 s: a pause
  for (int k = 0; k < 200; ++k) law_.step(input(30.0, a, 0.0));
  EXPECT_EQ(law_.step(input(30.0, a, 0.0)).motor_torque_nm, 0.0);  // 0.6 s: a stop
}

// GIVEN pedalling WHEN the angle jumps by 120° in one tick THEN the history restarts (no assist)
TEST_F(DpptTest, AngleJumpRestarts) {
  double angle = 0.0;
  for (int k = 0; k < 2000; ++k, angle += 6e-3)
    law_.step(input(30.0, std::fmod(angle, kTwoPi), 6.0));
  angle += 2.0 * kPi / 3.0;
  EXPECT_EQ(law_.step(input(30.0, std::fmod(angle, kTwoPi), 6.0)).motor_torque_nm, 0.0);
  EXPECT_EQ(law_.delay_line().travelled_bins(), 0U);
}

// GIVEN a hand-over while pedalling WHEN reset with the last input THEN assist continues without the quarter-turn gap
TEST_F(DpptTest, ResetWhilePedallingKeepsAssist) {
  FSeed seed{};
  seed.last_command.motor_torque_nm = 25.0;
  seed.last_input = input(30.0, 1.0, 6.0);
  law_.reset(seed);
  double out = 0.0;
  for (int k = 0; k < 300; ++k)
    out = law_.step(input(30.0, 1.0 + 6e-3 * (k + 1), 6.0)).motor_torque_nm;
  EXPECT_NEAR(out, 45.0 * 30.0 / 30.0, 1e-9);  // the delay line was filled with the seed torque
}

// GIVEN the fixed twin WHEN run on the same ride (same bins) THEN it agrees within 1e-5 N·m
TEST_F(DpptTest, FixedTwinSpotCheck) {
  EXPECT_LE((max_twin_difference<Pair<flt::Dppt, fixed::Dppt>>(round_trip(params_), params_,
                                                               make_mixed_ride())),
            1e-5);
}

}  // namespace
}  // namespace ebike::law_test
