#include "ebike/sim/scenario.hpp"
#include "ebike/scenario/load.hpp"
#include "ebike/sim/simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace ebike::sim {
namespace {

namespace fs = std::filesystem;

class ScenarioTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("ebike_scenario_test_" +
            std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }
  // Loads a malformed file and checks that the error names the file, line and field.
  void expect_error(const std::string& text, unsigned line, const std::string& field) const {
    const fs::path p = write("bad.toml", text);
    const scenario::LoadResult r = scenario::load_scenario_file(p);
    ASSERT_FALSE(r.ok()) << text;
    EXPECT_EQ(r.error().file, p.string());
    EXPECT_EQ(r.error().line, line) << r.error().to_string();
    EXPECT_EQ(r.error().field, field) << r.error().to_string();
    EXPECT_NE(r.error().to_string().find(p.string() + ":" + std::to_string(line) + ":"),
              std::string::npos);
  }
  fs::path dir_;
};

TEST_F(ScenarioTest, PiecewiseInterpolatesHoldsAndSteps) {
  // GIVEN breakpoints with a repeated x WHEN evaluated before, between, at and after THEN it holds, interpolates and steps
  Piecewise p{{{0.0, 0.0}, {10.0, 1.0}, {10.0, 3.0}, {20.0, 5.0}}};
  EXPECT_EQ(p.at(-5.0), 0.0);
  EXPECT_NEAR(p.at(5.0), 0.5, 1e-12);
  EXPECT_EQ(p.at(10.0), 3.0);
  EXPECT_NEAR(p.at(15.0), 4.0, 1e-12);
  EXPECT_EQ(p.at(99.0), 5.0);
  EXPECT_EQ(Piecewise{}.at(3.0), 0.0);
}

TEST_F(ScenarioTest, EveryShippedScenarioLoadsAndRuns) {
  // GIVEN the scenario files in core_float/scenarios WHEN each is loaded and run for 2 s THEN all load and give finite states
  const fs::path dir = fs::path(EBIKE_SOURCE_DIR) / "core_float" / "scenarios";
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml") continue;
    const scenario::LoadResult r = scenario::load_scenario_file(entry.path());
    ASSERT_TRUE(r.ok()) << r.error().to_string();
    names.push_back(r.scenario().name);
    Scenario s = r.scenario();
    Simulator sim(s);
    for (int i = 0; i < 2000; ++i) sim.step(0.0);
    EXPECT_TRUE(std::isfinite(sim.truth().speed_mps)) << entry.path();
    EXPECT_GE(sim.truth().speed_mps, 0.0) << entry.path();
  }
  for (const char* expected : {"flat", "hill_3deg", "headwind", "tailwind", "ho_30s_30cpm",
                               "stop_and_go", "cruise_25kmh_stop_pedalling"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  }
}

TEST_F(ScenarioTest, HoFileMatchesTheScenarioBuiltInCode) {
  // GIVEN ho_30s_30cpm.toml WHEN loaded THEN it equals ho_30s_30cpm_scenario() in every field that matters
  const auto r = scenario::load_scenario_file(fs::path(EBIKE_SOURCE_DIR) /
                                              "core_float/scenarios/ho_30s_30cpm.toml");
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  const Scenario& f = r.scenario();
  const Scenario c = ho_30s_30cpm_scenario();
  EXPECT_EQ(f.bike_preset, c.bike_preset);
  EXPECT_EQ(f.bike.total_mass_kg(), c.bike.total_mass_kg());
  EXPECT_NEAR(f.bike.crank_to_wheel_torque_ratio, c.bike.crank_to_wheel_torque_ratio, 1e-12);
  EXPECT_EQ(f.rider.model, c.rider.model);
  EXPECT_EQ(f.rider.mean_torque_nm, c.rider.mean_torque_nm);
  EXPECT_NEAR(f.rider.cadence_rad_s, c.rider.cadence_rad_s, 1e-12);
  EXPECT_EQ(f.rider.initial_crank_angle_rad, c.rider.initial_crank_angle_rad);
  EXPECT_EQ(f.duration_s, c.duration_s);
  EXPECT_EQ(f.dt_s, c.dt_s);
  EXPECT_EQ(f.seed, c.seed);
}

TEST_F(ScenarioTest, OverridesAndUnitsAreApplied) {
  // GIVEN a file with bike overrides and slopes in degrees WHEN loaded THEN the preset is overridden and slopes are in rad
  const auto p = write("ok.toml", R"(name = "x"
[bike]
preset = "ho_50kg"
rider_mass_kg = 55
[bike.motor]
max_torque_nm = 30.0
[road]
axis = "time"
slope_deg = [[0.0, 0.0], [5.0, 3.0]]
[events]
assist_level = [[0.0, 1], [3.0, 4]]
brake = [[1.0, 2.0]]
)");
  const auto r = scenario::load_scenario_file(p);
  ASSERT_TRUE(r.ok()) << r.error().to_string();
  EXPECT_EQ(r.scenario().bike.rider_mass_kg, 55.0);
  EXPECT_EQ(r.scenario().bike.motor.max_torque_nm, 30.0);
  EXPECT_EQ(r.scenario().road.axis, RoadAxis::Time);
  EXPECT_NEAR(r.scenario().road.slope_rad.at(5.0), 3.0 * 3.14159265358979323846 / 180.0, 1e-12);
  ASSERT_EQ(r.scenario().events.assist_level.size(), 2u);
  EXPECT_EQ(r.scenario().events.assist_level[1].level, 4);
}

TEST_F(ScenarioTest, UnknownKeyNamesFileLineAndField) {
  // GIVEN a misspelt rider key on line 4 WHEN loaded THEN the error names the file, line 4 and rider.mean_torqe_nm
  expect_error("name = \"x\"\n[rider]\nmodel = \"wilberts\"\nmean_torqe_nm = 30.0\n", 4,
               "rider.mean_torqe_nm");
}

TEST_F(ScenarioTest, WrongTypeNamesFileLineAndField) {
  // GIVEN a string where a number belongs WHEN loaded THEN the error names line 3 and duration_s
  expect_error("name = \"x\"\n\nduration_s = \"thirty\"\n", 3, "duration_s");
}

TEST_F(ScenarioTest, OutOfRangeNamesFileLineAndField) {
  // GIVEN a negative rider mass on line 3 WHEN loaded THEN the error names bike.rider_mass_kg on line 3
  expect_error("[bike]\npreset = \"ho_70kg\"\nrider_mass_kg = -70.0\n", 3, "bike.rider_mass_kg");
}

TEST_F(ScenarioTest, UnknownPresetAndEnumValuesAreErrors) {
  // GIVEN an unknown preset, then an unknown rider model WHEN loaded THEN each error names its line and field
  expect_error("[bike]\npreset = \"ho_80kg\"\n", 2, "bike.preset");
  expect_error("[rider]\n\nmodel = \"lazy\"\n", 3, "rider.model");
}

TEST_F(ScenarioTest, BadTablesAndArraysAreErrors) {
  // GIVEN a reversed brake window, unsorted slope breakpoints, a non-integer assist level, an unknown table WHEN loaded THEN each error names its line and element
  expect_error("[events]\nbrake = [[1.0, 2.0],\n [5.0, 4.0]]\n", 3, "events.brake[1]");
  expect_error("[road]\nslope_deg = [[10.0, 1.0], [5.0, 2.0]]\n", 2, "road.slope_deg[1]");
  expect_error("[events]\nassist_level = [[0.0, 2.5]]\n", 2, "events.assist_level[0]");
  expect_error("name = \"x\"\n[weather]\nrain = true\n", 2, "weather");
  expect_error("[sensors]\nhall_pole_pairs = 20.5\n", 2, "sensors.hall_pole_pairs");
}

TEST_F(ScenarioTest, SyntaxErrorNamesFileAndLine) {
  // GIVEN a TOML syntax error on line 2 WHEN loaded THEN the error names the file and line 2
  const fs::path p = write("syntax.toml", "name = \"x\"\nduration_s = = 3\n");
  const auto r = scenario::load_scenario_file(p);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().file, p.string());
  EXPECT_EQ(r.error().line, 2u);
}

TEST_F(ScenarioTest, MissingFileIsAnErrorNotAnExit) {
  // GIVEN a path that does not exist WHEN loaded THEN an error naming the path comes back
  const auto r = scenario::load_scenario_file(dir_ / "nope.toml");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().to_string().find("nope.toml"), std::string::npos);
}

}  // namespace
}  // namespace ebike::sim
