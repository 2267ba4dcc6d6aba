// What the control loop reads from and writes to each tick: a backend (the built-in simulated
// bike, a recorded ride, or the motor-controller link of seed 002).
//
// Conventions
// - Units and signs as ebike::law (SI; positive torque forward).
// - read() and write() run on the control thread once per tick: no allocation, no blocking
//   (a backend whose I/O could block does it with non-blocking calls and reports stale data),
//   no logging. open()/close() run on the management thread.
// - write(0) is always safe; on any backend fault the loop writes zero torque.
// - Drivetrain: a backend drives one drivetrain, fixed for its life (drivetrain()). Torque
//   backends use read()/write(); a CVT backend (the power-split CVT of seed 002, e.g. cvt_sim)
//   uses read_cvt()/write_cvt() instead: measurements as ebike/cvt/signals.hpp (wrapped sensor
//   angles, SI), command = MG1 target speed + MG2 target torque + the torque cap of MG1's speed
//   loop (set by the CVT limiter; <= 0 = MG1 free, which is what a stop or a fault writes:
//   docs/cvt-control.md "MG1 torque cap"). The loop calls only the pair
//   of its backend's drivetrain; the other pair keeps its safe default (no data / ignored).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "ebike/assistd/drivetrain.hpp"
#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/signals.hpp"
#include "ebike/float/conditioning/torque_sensor.hpp"
#include "ebike/law/conditioning.hpp"

namespace ebike::assistd {

struct BackendFrame {
  std::uint64_t time_us = 0;     // backend time of the sample
  double pedal_torque_nm = 0.0;  // crank axle, both legs
  double crank_angle_rad = 0.0;  // [0, 2π)
  double cadence_rad_s = 0.0;
  double wheel_speed_mps = 0.0;
  bool brake = false;
  bool walk = false;
  bool valid = true;  // false: no fresh data this tick (link timeout, end of replay)
  // The raw readings behind the SI fields, for the input-conditioning stage
  // (LoopConfig::conditioning_enabled). Only backends that see the sensors fill them (the
  // simulator); has_raw false: the loop uses the SI fields as they are.
  bool has_raw = false;
  law::RawSensorInput raw{};
};

// One tick of a CVT backend: the estimator's measurement vector and the rider's brake.
struct CvtFrame {
  std::uint64_t time_us = 0;  // backend time of the sample
  cvt::Measurement measurement{};
  bool brake = false;
  bool valid = true;  // false: no fresh data this tick (the loop forces the limiter's safe mode)
  // The backend's state jumped (a new simulator lap): the loop restarts the estimator.
  bool restarted = false;
};

struct BackendStatus {
  bool ok = true;
  bool finished = false;     // replay reached its end
  std::uint64_t errors = 0;  // CRC / sequence / I/O errors seen
  std::string description;   // human-readable, for status (management thread only)
};

class Backend {
 public:
  virtual ~Backend() = default;
  Backend() = default;
  Backend(const Backend&) = delete;
  Backend& operator=(const Backend&) = delete;

  // Control thread, once per tick, in this order: read, then write with this tick's command.
  virtual void read(BackendFrame& frame) noexcept = 0;
  virtual void write(double motor_torque_nm) noexcept = 0;
  // CVT drivetrain (drivetrain() == kCvt), control thread, once per tick in this order.
  // Defaults: no data; commands ignored.
  virtual void read_cvt(CvtFrame& frame) noexcept { frame.valid = false; }
  virtual void write_cvt(const cvt::Command& /*command*/) noexcept {}
  // Management thread.
  [[nodiscard]] virtual Drivetrain drivetrain() const noexcept { return Drivetrain::kTorque; }
  // The CVT's gears, inertias and motors (the estimator's and the limiter's model); only
  // meaningful for a CVT backend.
  [[nodiscard]] virtual cvt::DrivetrainParams cvt_drivetrain() const { return {}; }
  [[nodiscard]] virtual BackendStatus status() const = 0;
  [[nodiscard]] virtual const char* name() const noexcept = 0;
  // The torque sensor and ADC front end behind raw.torque_adc_counts, when the backend knows
  // it (the simulator does): the daemon derives the conditioning stage's count thresholds and
  // calibration from it unless [conditioning.torque_sensor] says otherwise. Management thread.
  [[nodiscard]] virtual std::optional<flt::TorqueSensorSpec> torque_sensor() const {
    return std::nullopt;
  }
};

}  // namespace ebike::assistd
