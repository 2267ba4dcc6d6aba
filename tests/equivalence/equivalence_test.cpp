// Float-vs-fixed equivalence of every law + the safety limiter on every shipped scenario.
//
// The float chain rides the scenario closed-loop; the fixed chain is fed the same per-tick
// inputs and every output sample is compared (ebike/harness/run.hpp). Both chains hold the
// same parameter values (harness::quantised), so the difference is arithmetic only.
//
// Tolerances: the derived per-law table shared with ebike-plugin-check,
// ebike/harness/law_tolerance.hpp (derivations there and in docs/laws.md,
// docs/observer-laws.md, docs/chen-lmi.md, docs/safety.md):
// - law output: harness::law_tolerance_nm(law);
// - motor output: the law's bound plus the limiter's, harness::kLimiterToleranceNm;
// - the limiter's state (assist / cut-off / walk / brake / latched) must agree on every tick.
#include <gtest/gtest.h>

#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

#include "ebike/harness/law_tolerance.hpp"
#include "ebike/harness/run.hpp"
#include "ebike/scenario/load.hpp"

namespace ebike::harness {
namespace {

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

  const double law_tol = harness::law_tolerance_nm(c.law).value_or(-1.0);
  ASSERT_GT(law_tol, 0.0) << "no tolerance derived for law " << c.law;
  const Tolerance tolerance{law_tol, law_tol + harness::kLimiterToleranceNm};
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
