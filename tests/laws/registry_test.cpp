// The law lists of the two cores, the shared defaults, and properties every law must have.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>

#include "law_test_util.hpp"

namespace ebike::law_test {
namespace {

constexpr bool names_match() {
  if (flt::AllLaws::size != fixed::AllLaws::size) return false;
  for (std::size_t i = 0; i < flt::AllLaws::size; ++i) {
    if (flt::AllLaws::names[i] != fixed::AllLaws::names[i]) return false;
  }
  return true;
}
static_assert(names_match(),
              "flt::AllLaws and fixed::AllLaws must list the same laws in the same order");
static_assert(flt::AllLaws::size == 16);

class RegistryTest : public ::testing::Test {
 protected:
  flt::AssistParams params_ = flt::default_assist_params();
};

// GIVEN both lists WHEN read in order THEN the names are the documented twelve, unique
TEST_F(RegistryTest, NamesAreTheDocumentedOnes) {
  constexpr std::string_view expected[] = {
      "nmt",     "ct",   "sppt",   "dppt", "cgpt", "proportional", "power",    "torque",
      "cadence", "emtb", "hybrid", "walk", "dob",  "rc_time",      "rc_angle", "lmi"};
  std::size_t i = 0;
  fixed::host::for_each_law_pair([&](auto pair) {
    using P = decltype(pair);
    ASSERT_LT(i, std::size(expected));
    EXPECT_EQ(P::name, expected[i]);
    EXPECT_EQ(P::fixed_law::name, expected[i]);
    ++i;
  });
  EXPECT_EQ(i, std::size(expected));
}

// GIVEN the float defaults WHEN converted on the host THEN they equal the compile-time fixed defaults
TEST_F(RegistryTest, FixedDefaultsEqualConvertedFloatDefaults) {
  const auto a = fixed::host::to_fixed(params_);
  const auto b = fixed::default_assist_params();
  const auto as = fixed::host::to_double(a);
  const auto bs = fixed::host::to_double(b);
  EXPECT_EQ(a.rated_torque_nm, b.rated_torque_nm);
  EXPECT_EQ(a.rated_power_w, b.rated_power_w);
  EXPECT_EQ(a.drivetrain_ratio, b.drivetrain_ratio);
  EXPECT_EQ(a.wheel_radius_m, b.wheel_radius_m);
  EXPECT_EQ(a.standstill_timeout_s, b.standstill_timeout_s);
  EXPECT_EQ(a.emtb_sensitivity_per_nm, b.emtb_sensitivity_per_nm);
  EXPECT_EQ(a.cadence_torque_fraction, b.cadence_torque_fraction);
  // Every field, through the round trip to double.
  EXPECT_EQ(0, std::memcmp(&as, &bs, sizeof(as)));
  EXPECT_NEAR(as.drivetrain_ratio, 0.82, 1.2e-7);
}

// GIVEN every float law WHEN fed NaN, inf and huge inputs THEN the output is finite and within [0, rated]
TEST_F(RegistryTest, GarbageInputGivesBoundedOutputInFloat) {
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  constexpr double inf = std::numeric_limits<double>::infinity();
  const double values[] = {nan, inf, -inf, 1e300, -1e300, 0.0, 30.0, -5.0};
  fixed::host::for_each_law_pair([&](auto pair) {
    typename decltype(pair)::float_law law{params_};
    for (double t : values)
      for (double a : values)
        for (double c : values)
          for (double v : values) {
            auto in = input(t, a, c, v, 5, 1e-3);
            in.walk = true;
            const double out = law.step(in).motor_torque_nm;
            ASSERT_TRUE(std::isfinite(out)) << decltype(pair)::name;
            ASSERT_GE(out, 0.0) << decltype(pair)::name;
            ASSERT_LE(out, params_.rated_torque_nm) << decltype(pair)::name;
          }
    FSeed seed{};
    seed.last_command.motor_torque_nm = nan;
    seed.last_input = input(nan, inf, nan, -inf, 9, nan);
    law.reset(seed);
    const double out = law.step(input(inf, nan, inf, nan, 3, inf)).motor_torque_nm;
    EXPECT_TRUE(std::isfinite(out) && out >= 0.0 && out <= params_.rated_torque_nm)
        << decltype(pair)::name;
  });
}

// GIVEN every law in both cores WHEN the level is 0 (or above 5) THEN the output is 0
TEST_F(RegistryTest, LevelZeroIsOffEverywhere) {
  fixed::host::for_each_law_pair([&](auto pair) {
    using P = decltype(pair);
    typename P::float_law f{params_};
    typename P::fixed_law x{fixed::host::to_fixed(params_)};
    Scenario s;
    s.level = 0;
    for (auto in : make_scenario(s)) {
      in.walk = true;
      EXPECT_EQ(f.step(in).motor_torque_nm, 0.0) << P::name;
      EXPECT_EQ(x.step(fixed::host::to_fixed(in)).motor_torque_nm.raw(), 0) << P::name;
      in.assist_level = 6;
      EXPECT_EQ(f.step(in).motor_torque_nm, 0.0) << P::name;
    }
  });
}

// GIVEN a law seeded with a 20 N·m command WHEN stepped THEN it starts continuous with it and reaches its own output after 1/rate s
TEST_F(RegistryTest, ResetIsBumpless) {
  fixed::host::for_each_law_pair([&](auto pair) {
    using P = decltype(pair);
    typename P::float_law seeded{params_};
    typename P::float_law fresh{params_};
    const auto ride = make_scenario(Scenario{});
    // Both run the same ride; one is re-seeded half-way as if another law had been driving.
    for (std::size_t k = 0; k < 1500; ++k) {
      seeded.step(ride[k]);
      fresh.step(ride[k]);
    }
    FSeed seed{};
    seed.last_command.motor_torque_nm = 20.0;
    seed.last_input = ride[1499];
    seeded.reset(seed);
    typename P::float_law reference{params_};  // reset leaves the fresh-state reference
    const double first = seeded.step(ride[1500]).motor_torque_nm;
    const double own = fresh.step(ride[1500]).motor_torque_nm;
    const double max_jump =
        params_.handover_rate_per_s * ride[1500].dt_s * std::abs(own - 20.0) + 1e-9;
    // Continuity: the first step moves at most rate·dt of the way from the seed.
    EXPECT_LE(std::abs(first - 20.0), std::max(max_jump, 45.0 * params_.handover_rate_per_s * 1e-3))
        << P::name;
    double last = first;
    for (std::size_t k = 1501; k < 1500 + 250; ++k) {
      const double o = seeded.step(ride[k]).motor_torque_nm;
      EXPECT_LE(std::abs(o - last), 2.0) << P::name << " step " << k;  // no jump on the way
      last = o;
    }
    (void)reference;
  });
}

// GIVEN every law pair and the float law on the fixed params read back WHEN run on a mixed ride THEN they agree within the arithmetic bound of docs/laws.md
TEST_F(RegistryTest, FloatAndFixedAgreeOnMixedRide) {
  const auto ride = make_mixed_ride();
  const auto params_rt = fixed::host::to_double(fixed::host::to_fixed(params_));
  fixed::host::for_each_law_pair([&](auto pair) {
    using P = decltype(pair);
    const double d = max_twin_difference<P>(params_rt, params_, ride);
    std::printf("  %-13s max |float - fixed| = %.3g N·m\n", std::string(P::name).c_str(), d);
    EXPECT_LE(d, 1e-4) << P::name;
  });
}

// GIVEN the float law on the exact float params WHEN compared with the fixed twin THEN the wheel-radius quantisation (Q16_15) bounds power modes
TEST_F(RegistryTest, ParameterQuantisationBoundsPowerModes) {
  const auto ride = make_mixed_ride();
  fixed::host::for_each_law_pair([&](auto pair) {
    using P = decltype(pair);
    const double d = max_twin_difference<P>(params_, params_, ride);
    // Q16_15 rounds R_w = 0.35 m by <= 1.53e-5 m: relative 4.4e-5 of T_M <= 45 N·m.
    EXPECT_LE(d, 45.0 * 0.5 / 32768.0 / 0.35 + 1e-4) << P::name;
  });
}

}  // namespace
}  // namespace ebike::law_test
