// Float-vs-fixed equivalence of every law + the safety limiter on every shipped scenario.
//
// The float chain rides the scenario closed-loop; the fixed chain is fed the same per-tick
// inputs and every output sample is compared (ebike/harness/run.hpp). Both chains hold the
// same parameter values (harness::quantised), so the difference is arithmetic only.
//
// Tolerances (derivations in docs/laws.md and docs/safety.md; q = Q8_23 LSB = 2^-23 N·m):
// - law output: the per-law bound of docs/laws.md: 1e-6 N·m for one or two rounded products
//   (torque, proportional, cadence), 1e-5 N·m for the ratio laws (sppt/dppt/cgpt: one rounded
//   division scaled by 45 N·m ≈ 26 q, plus the hand-over blend ≤ 1.5e-5 N·m) and emtb (≤ 39 q),
//   5e-5 N·m for the power laws (Q16_15 power ≈ 8e-5 W divided by ω ≥ 2.86 rad/s), and
//   1.5e-5 N·m for the constant laws (exact constants; the hand-over blend only).
// - lmi (Chen, docs/chen-lmi.md): an integrator replayed open loop. Per tick its Q6_25 integral
//   differs by <= 0.5 LSB (1.5e-8) + k2 × (0.5 LSB of Q2_29 + |Δx1|·dt) <= 1.7e-8 N·m, so after
//   the longest scenario (70 s = 70000 ticks) <= 1.19e-3 N·m; plus |k1| × 1.1e-5 m/s from the
//   v_d low-pass (0.5 LSB of Q4_27 per tick / (rate·dt)) and 1.6e-5 N·m of eq (10) and the
//   hand-over: 1.3e-3 N·m.
// - motor output: the law's bound plus the limiter's: every tick of a slew ramp rounds
//   rate × dt once (≤ 0.5 q), and a full ramp lasts ≤ 1000 ticks at 50 N·m/s → ≤ 500 q =
//   6e-5 N·m; the fade and the power cap add ≤ 2e-5 N·m (docs/safety.md): 1e-4 N·m.
// - the limiter's state (assist / cut-off / walk / brake / latched) must agree on every tick.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "ebike/harness/run.hpp"
#include "ebike/scenario/load.hpp"

namespace ebike::harness {
namespace {

constexpr double kLimiterToleranceNm = 1e-4;

double law_tolerance_nm(std::string_view law) {
  // Fan (docs/observer-laws.md, "Float vs fixed"). dob: the Q-filter states stick within
  // 0.5 LSB / (increment coefficient): M_eq × 3.0e-5 m/s² + B_v × 6e-5 m/s + 6e-5 N = 3.6e-3 N
  // of bias b; replayed open loop, the law's own feedback (U → observer, 1/(1 − Q) ≈ 1/(2s))
  // integrates it at ½ per second: ≤ b·T/2 = 0.126 N over T = 70 s, × r_F 0.35 = 4.4e-2.
  // rc_time: per 0.05 s sample δ ≤ 1.6e-5 N (e in Q1_30 × K_rr ≤ 2.26e3); the internal model (poles on the unit circle)
  // replayed open loop adds at most n·δ/(2 sin ω_h), n ≤ 1400 samples (70 s), ω_h ≥ π/40:
  // 0.143 N × 0.35 = 5e-2. rc_angle: per sector δ ≤ 1.2e-4 N (Q4_27 high-pass, Q1_30 e, × 1/b_c
  // 3.6e3), repeated once per turn through q (|q| ≤ 1): ≤ 140 turns in 70 s → 1.7e-2 N, + γ·u
  // 1.8e-4 N: × 0.35 = 6e-3.
  static const std::map<std::string_view, double, std::less<>> table{
      {"nmt", 1.5e-5},  {"ct", 1.5e-5},         {"walk", 1.5e-5},  {"cadence", 1e-6},
      {"torque", 1e-6}, {"proportional", 1e-6}, {"emtb", 1e-5},    {"sppt", 1e-5},
      {"dppt", 1e-5},   {"cgpt", 1e-5},         {"power", 5e-5},   {"hybrid", 5e-5},
      {"lmi", 1.3e-3},  {"dob", 4.5e-2},        {"rc_time", 5e-2}, {"rc_angle", 6e-3}};
  const auto it = table.find(law);
  return it == table.end() ? -1.0 : it->second;
}

std::vector<std::filesystem::path> scenario_files() {
  std::vector<std::filesystem::path> files;
  for (const auto& entry :
       std::filesystem::directory_iterator(EBIKE_SOURCE_DIR "/core_float/scenarios")) {
    if (entry.path().extension() == ".toml") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

struct Case {
  std::filesystem::path file;
  std::string law;
};

// Readable parameter in test output and ctest names (instead of the raw bytes).
void PrintTo(const Case& c, std::ostream* os) { *os << c.file.stem().string() << "/" << c.law; }

std::vector<Case> all_cases() {
  std::vector<Case> cases;
  for (const auto& file : scenario_files()) {
    for (auto law : law_names()) cases.push_back({file, std::string(law)});
  }
  return cases;
}

class EquivalenceTest : public ::testing::TestWithParam<Case> {};

// GIVEN a shipped scenario and a law WHEN the float chain rides it and the fixed chain replays its
// inputs THEN every law and motor sample agrees within the Q-format bound and the states match.
TEST_P(EquivalenceTest, FixedMatchesFloatOnEverySample) {
  const Case& c = GetParam();
  const auto loaded = scenario::load_scenario_file(c.file);
  ASSERT_TRUE(loaded.ok()) << loaded.error().to_string();
  sim::Scenario scenario = loaded.scenario();
  // A scenario without assist-level events would ride at level 0 (assist off) and compare
  // nothing but zeros: ride those at level 3.
  if (scenario.events.assist_level.empty()) scenario.events.assist_level = {{0.0, 3}};

  const double law_tol = law_tolerance_nm(c.law);
  ASSERT_GT(law_tol, 0.0) << "no tolerance derived for law " << c.law;
  const Tolerance tolerance{law_tol, law_tol + kLimiterToleranceNm};
  const ChainConfig config = configure_for(scenario, default_chain_config());
  const EquivalenceReport report = compare_float_fixed(scenario, c.law, config, tolerance);

  ASSERT_GT(report.samples, 100u);
  EXPECT_LE(report.law_error.max_abs_nm, tolerance.law_torque_nm)
      << "law output, worst at tick " << report.law_error.worst_tick << ": float "
      << report.law_error.float_at_worst_nm << " vs fixed " << report.law_error.fixed_at_worst_nm;
  EXPECT_LE(report.motor_error.max_abs_nm, tolerance.motor_torque_nm)
      << "motor output, worst at tick " << report.motor_error.worst_tick << ": float "
      << report.motor_error.float_at_worst_nm << " vs fixed "
      << report.motor_error.fixed_at_worst_nm;
  EXPECT_EQ(report.state_mismatches, 0u);
  RecordProperty("law_max_abs_nm", ::testing::PrintToString(report.law_error.max_abs_nm));
  RecordProperty("motor_max_abs_nm", ::testing::PrintToString(report.motor_error.max_abs_nm));
}

INSTANTIATE_TEST_SUITE_P(AllScenariosAllLaws, EquivalenceTest, ::testing::ValuesIn(all_cases()),
                         [](const ::testing::TestParamInfo<Case>& param_info) {
                           return param_info.param.file.stem().string() + "_" +
                                  param_info.param.law;
                         });

// GIVEN the shipped scenarios WHEN counted THEN the harness really has something to compare
// (an empty directory would make the suite above vacuous).
TEST(EquivalenceSuiteTest, EveryLawAndScenarioIsCovered) {
  EXPECT_GE(scenario_files().size(), 7u);
  EXPECT_EQ(law_names().size(), 16u);
}

}  // namespace
}  // namespace ebike::harness
