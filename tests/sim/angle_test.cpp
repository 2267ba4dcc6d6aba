// ebike/math/angle.hpp: the float core's one angle wrap (rider model, CVT sensors, CVT law).
#include "ebike/math/angle.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

namespace ebike::math {
namespace {

class AngleTest : public ::testing::Test {
 protected:
  static double ulp(double x) {
    const double a = std::fabs(x);
    return std::nextafter(a, std::numeric_limits<double>::infinity()) - a;
  }
};

TEST_F(AngleTest, AnglesInsideOneTurnAreReturnedUnchanged) {
  // GIVEN angles already in [0, 2π), the smallest and the largest included WHEN wrapped THEN each comes back bit for bit (fmod is exact and no correction applies)
  const double largest = std::nextafter(kTwoPiRad, 0.0);
  for (const double a : {0.0, std::numeric_limits<double>::denorm_min(), 1e-300, 0.5, 1.0,
                         3.141592653589793, 6.0, largest}) {
    EXPECT_EQ(wrap_angle_rad(a), a) << a;
  }
}

TEST_F(AngleTest, WholeTurnsWrapToZero) {
  // GIVEN ±2π and ±2π·k for k up to 2^20 (exact products of the double 2π by a power of two or a small integer) WHEN wrapped THEN the result is 0: fmod of an exact multiple is exactly 0
  EXPECT_EQ(wrap_angle_rad(kTwoPiRad), 0.0);
  EXPECT_EQ(wrap_angle_rad(-kTwoPiRad), 0.0);
  for (const double k : {2.0, 3.0, 7.0, 1024.0, 1048576.0}) {
    EXPECT_EQ(wrap_angle_rad(k * kTwoPiRad), 0.0) << k;
    EXPECT_EQ(wrap_angle_rad(-k * kTwoPiRad), 0.0) << k;
  }
}

TEST_F(AngleTest, ATinyNegativeAngleIsTheStartOfTheTurnNotTwoPi) {
  // GIVEN -1e-18 rad (fmod leaves it; + 2π rounds to exactly 2π, ulp(2π) = 8.9e-16) and -1e-15 rad (representable below 2π) WHEN wrapped THEN the first is 0, the second 2π - 1e-15 to one rounding, and both are < 2π
  EXPECT_EQ(wrap_angle_rad(-1e-18), 0.0);
  const double w = wrap_angle_rad(-1e-15);
  EXPECT_LT(w, kTwoPiRad);
  EXPECT_EQ(w, kTwoPiRad + -1e-15);
  EXPECT_NEAR(w, kTwoPiRad - 1e-15, 0.5 * ulp(kTwoPiRad));
}

TEST_F(AngleTest, AnAngleKTurnsAwayWrapsBackToItselfWithinTheInputsRounding) {
  // GIVEN theta = x + k·2π for x inside the turn and |k| <= 1000 WHEN wrapped THEN the result is x within the roundings of building theta (half an ulp of k·2π and of the sum) plus, for a negative theta, half an ulp of 2π for the correction: fmod itself adds nothing
  for (const double x : {0.25, 1.0, 3.0, 5.5}) {
    for (int k = -1000; k <= 1000; k += 37) {
      const double turns = static_cast<double>(k) * kTwoPiRad;
      const double theta = x + turns;
      const double tol = 0.5 * (ulp(turns) + ulp(theta) + (theta < 0.0 ? ulp(kTwoPiRad) : 0.0));
      const double w = wrap_angle_rad(theta);
      EXPECT_NEAR(w, x, tol) << "x " << x << " k " << k;
    }
  }
}

TEST_F(AngleTest, NonFiniteInputGivesNaNAndHugeInputStaysInTheTurn) {
  // GIVEN NaN, ±inf, ±1e300 and ±DBL_MAX WHEN wrapped THEN the non-finite ones give NaN (the documented contract: callers test isfinite) and the finite ones land in [0, 2π)
  constexpr double kInf = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(std::isnan(wrap_angle_rad(std::numeric_limits<double>::quiet_NaN())));
  EXPECT_TRUE(std::isnan(wrap_angle_rad(kInf)));
  EXPECT_TRUE(std::isnan(wrap_angle_rad(-kInf)));
  for (const double a : {1e300, -1e300, std::numeric_limits<double>::max(),
                         std::numeric_limits<double>::lowest(), 1e17, -1e17}) {
    const double w = wrap_angle_rad(a);
    EXPECT_GE(w, 0.0) << a;
    EXPECT_LT(w, kTwoPiRad) << a;
  }
}

TEST_F(AngleTest, RandomAnglesLandInTheTurnAWholeNumberOfTurnsAway) {
  // GIVEN 100,000 random angles in ±1e4 rad WHEN wrapped THEN each result is in [0, 2π) and (theta - wrap) / 2π is an integer within the rounding of the correction (half an ulp of 2π over 2π) and of the division
  std::mt19937_64 rng(20261212u);
  std::uniform_real_distribution<double> dist(-1e4, 1e4);
  for (int i = 0; i < 100000; ++i) {
    const double theta = dist(rng);
    const double w = wrap_angle_rad(theta);
    ASSERT_GE(w, 0.0) << theta;
    ASSERT_LT(w, kTwoPiRad) << theta;
    const double n = (theta - w) / kTwoPiRad;
    // theta - w is exact to half an ulp of |theta| <= 1e4 (ulp 1.8e-12) plus the correction's
    // half ulp of 2π: relative to one turn below 2e-12.
    ASSERT_NEAR(n, std::round(n), 2e-12) << theta;
  }
}

}  // namespace
}  // namespace ebike::math
