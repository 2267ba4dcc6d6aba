// flt::TorqueSensorSpec: one description of the torque sensor and its ADC front end, from
// which the conditioning stage's count thresholds and the simulator's sensor model come.
#include "ebike/float/conditioning/torque_sensor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "ebike/sim/sensors.hpp"

namespace ebike::flt {
namespace {

class TorqueSensorTest : public ::testing::Test {};

TEST_F(TorqueSensorTest, StageDefaultsAreTheProductDescription) {
  // GIVEN the product description (819 counts per sensor volt) WHEN applied to a parameter
  // set THEN every torque field equals law::ConditioningParams' defaults: 0.5 V → 410,
  // 3.5 V → 2867, 0.7 ± 0.1 V → 573 [491, 655], 1.3 V and 2.6 V above zero → 1065 and 2129,
  // drift band 0.94 N·m → 25 counts, drift rate 0.0751 N·m/s → 512/256 counts/s.
  const ConditioningParams defaults{};
  ConditioningParams p;
  p.open_below_counts = 1;  // scribble, so the test sees that apply wrote them
  p.short_above_counts = 2;
  p.calibration_points = 7;
  ASSERT_TRUE(apply_torque_sensor(product_torque_sensor(), p));
  EXPECT_NEAR(product_torque_sensor().counts_per_volt(), 819.0, 1e-9);
  EXPECT_EQ(p.open_below_counts, defaults.open_below_counts);
  EXPECT_EQ(p.short_above_counts, defaults.short_above_counts);
  EXPECT_EQ(p.nominal_zero_counts, defaults.nominal_zero_counts);
  EXPECT_EQ(p.zero_min_counts, defaults.zero_min_counts);
  EXPECT_EQ(p.zero_max_counts, defaults.zero_max_counts);
  EXPECT_EQ(p.drift_band_counts, defaults.drift_band_counts);
  EXPECT_EQ(p.drift_rate_x256_per_s, defaults.drift_rate_x256_per_s);
  ASSERT_EQ(p.calibration_points, defaults.calibration_points);
  for (std::size_t i = 0; i < law::kMaxCalibrationPoints; ++i) {
    EXPECT_EQ(p.calibration[i].counts_above_zero, defaults.calibration[i].counts_above_zero);
    EXPECT_EQ(p.calibration[i].torque_nm, defaults.calibration[i].torque_nm);
  }
}

TEST_F(TorqueSensorTest, HoLabAdcMakesFullScaleTheShort) {
  // GIVEN Ho's sensor straight into a 12-bit 3.3 V ADC (4095/3.3 = 1241 counts/V) WHEN applied
  // THEN open = round(0.5 · 1241) = 620, zero = round(0.7 · 1241) = 869 within [745, 993], the
  // 3.5 V short is beyond full scale so full scale itself is the short (4094: counts > 4094),
  // and the table's top is 2.6 V · 1240.9 = 3226.4 → 3226 counts above zero at 80 N·m.
  ConditioningParams p;
  ASSERT_TRUE(apply_torque_sensor(ho_lab_torque_sensor(), p));
  EXPECT_EQ(p.open_below_counts, 620);
  EXPECT_EQ(p.nominal_zero_counts, 869);
  EXPECT_EQ(p.zero_min_counts, 745);
  EXPECT_EQ(p.zero_max_counts, 993);
  EXPECT_EQ(p.short_above_counts, 4094);
  ASSERT_EQ(p.calibration_points, 3);
  EXPECT_EQ(p.calibration[2].counts_above_zero, 3226);
  EXPECT_EQ(p.calibration[2].torque_nm, 80.0);
  EXPECT_TRUE(conditioning_params_valid(p));
}

TEST_F(TorqueSensorTest, SimulatedSensorAndStageAgreeOnTorque) {
  // GIVEN the simulator's sensor model and the stage's calibration built from the same
  // description (Ho lab and product), noise off WHEN torques 0..79 N·m are measured and the
  // counts go through the stage's table with the nominal zero THEN the stage reads the applied
  // torque within one ADC count (1/(counts per N·m)) plus the table's 0.5-count point rounding.
  for (const TorqueSensorSpec& spec : {ho_lab_torque_sensor(), product_torque_sensor()}) {
    ConditioningParams p;
    ASSERT_TRUE(apply_torque_sensor(spec, p));
    const TorqueConditioner stage(p);
    sim::AnalogTorqueSensor sensor(sim::analog_torque_sensor(spec, 0.0), 1);
    const double nm_per_count = 1.0 / (spec.counts_per_volt() * spec.gain_v_per_nm);
    for (double t = 0.0; t < 79.5; t += 0.5) {
      static_cast<void>(sensor.measure(t));
      const auto counts = static_cast<std::int32_t>(sensor.last_counts());
      bool saturated = false;
      const double read = stage.calibrate((counts - p.nominal_zero_counts) * 256, saturated);
      EXPECT_NEAR(read, t, 1.5 * nm_per_count) << "at " << t << " N·m";
      EXPECT_FALSE(saturated);
      EXPECT_LE(counts, p.short_above_counts) << "a valid torque must not read as a short";
    }
  }
}

TEST_F(TorqueSensorTest, CalibrationPointsBecomeCountsAboveTheZero) {
  // GIVEN a per-sensor calibration {0.65 V, 0}, {1.9 V, 35 N·m}, {3.2 V, 75 N·m} on the product
  // front end WHEN applied THEN the zero is round(0.65 · 819) = 532 and the points are the volt
  // differences × 819: 1024 and 2088 counts above the zero, torques unchanged.
  TorqueSensorSpec spec = product_torque_sensor();
  spec.calibration_points = 3;
  spec.calibration[0] = {0.65, 0.0};
  spec.calibration[1] = {1.9, 35.0};
  spec.calibration[2] = {3.2, 75.0};
  ConditioningParams p;
  ASSERT_TRUE(apply_torque_sensor(spec, p));
  EXPECT_EQ(p.nominal_zero_counts, 532);
  EXPECT_EQ(p.calibration[1].counts_above_zero, 1024);  // 1.25 V · 819 = 1023.75
  EXPECT_EQ(p.calibration[2].counts_above_zero, 2088);  // 2.55 V · 819 = 2088.45
  EXPECT_EQ(p.calibration[2].torque_nm, 75.0);
  EXPECT_DOUBLE_EQ(spec.volts_at(35.0), 1.9);
  EXPECT_TRUE(conditioning_params_valid(p));
}

TEST_F(TorqueSensorTest, UnusableDescriptionsAreRejectedWithAReason) {
  // GIVEN descriptions that cannot work WHEN checked THEN each gets an error and apply leaves
  // the parameters unchanged.
  auto rejected = [](TorqueSensorSpec s) {
    ConditioningParams p;
    const ConditioningParams before = p;
    const char* why = torque_sensor_error(s);
    EXPECT_NE(why, nullptr);
    EXPECT_FALSE(apply_torque_sensor(s, p));
    EXPECT_EQ(p.open_below_counts, before.open_below_counts);
    return why != nullptr ? std::string(why) : std::string();
  };
  TorqueSensorSpec s = product_torque_sensor();
  s.short_above_v = 3.2;  // below the 3.3 V top
  EXPECT_NE(rejected(s).find("short_above_v"), std::string::npos);
  s = product_torque_sensor();
  s.front_end_gain = 1.0;   // no divider ...
  s.max_torque_nm = 120.0;  // ... and a top of 0.7 + 3.9 = 4.6 V > the 3.3 V ADC
  s.short_above_v = 5.0;
  EXPECT_NE(rejected(s).find("full scale"), std::string::npos);
  s = product_torque_sensor();
  s.open_below_v = 0.65;  // above the lowest plausible zero (0.6 V)
  EXPECT_NE(rejected(s).find("open_below_v"), std::string::npos);
  s = product_torque_sensor();
  s.adc_bits = 20;
  EXPECT_NE(rejected(s).find("adc_bits"), std::string::npos);
  s = product_torque_sensor();
  s.calibration_points = 2;
  s.calibration[0] = {0.7, 0.0};
  s.calibration[1] = {0.6, 10.0};  // volts decrease
  EXPECT_NE(rejected(s).find("increase"), std::string::npos);
  s.calibration[1] = {std::nan(""), 10.0};
  EXPECT_NE(rejected(s).find("finite"), std::string::npos);
  EXPECT_EQ(torque_sensor_error(product_torque_sensor()), nullptr);
  EXPECT_EQ(torque_sensor_error(ho_lab_torque_sensor()), nullptr);
}

}  // namespace
}  // namespace ebike::flt
