// The built-in backends (sim, replay) and the factory that picks one by name.
//
// Conventions
// - Units and signs as backend.hpp (SI, positive torque forward).
// - Construction (the factory) runs on the management thread and may allocate, read files and
//   fail with an error naming the key, file, line and column; read()/write() never allocate.
// - sim: ebike::sim::Simulator over a scenario (built-in ho_30s_30cpm or a scenario file),
//   stepped with the loop period inside write(); with loop = true it starts over when the
//   scenario ends (copy-assigning a pristine simulator built at start-up: no allocation).
// - replay: a recorded ride (CSV, format in docs/daemon.md), parsed fully at construction.
//   realtime = true plays it against the monotonic clock (the sample whose time has come);
//   false plays one row per tick. At the end: loop, or valid = false (zero torque) + finished.
// - cvt_sim: ebike::cvt::Simulator (the power-split CVT bike of seed 002) over one of the
//   cvt::scenarios presets, by name; drivetrain kCvt (read_cvt / write_cvt). write_cvt() steps
//   it one loop period with the command held; with loop = true it starts over at the end of
//   the scenario (Simulator::reset(): fixed-size state, no allocation) and flags the frame
//   `restarted` so that the estimator starts over too.
// - Adding a backend (the motor-controller link): one line in backend_makers() (backends.cpp).
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <optional>

#include "ebike/assistd/backend.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/sim/scenario.hpp"
#include "ebike/sim/simulator.hpp"

namespace ebike::assistd {

struct SimBackendConfig {
  std::filesystem::path scenario_file;  // empty: the built-in ho_30s_30cpm ride
  bool loop = true;                     // start over at the end of the scenario
  double duration_s = 0.0;              // > 0: overrides the scenario's duration
};

struct ReplayBackendConfig {
  std::filesystem::path file;
  bool realtime = true;
  bool loop = false;
};

struct CvtSimBackendConfig {
  std::string scenario = "start_from_standstill";  // a cvt::scenarios preset (cvt_scenario_names())
  bool loop = true;                                // start over at the end of the scenario
  double duration_s = 0.0;                         // > 0: overrides the scenario's duration
  bool mg2_fitted = true;  // false: the MG2-less roller-stand variant (seed 002 sec. 4.3)
};

struct BackendConfig {
  std::string kind = "sim";
  std::uint32_t period_us = 1000;  // the loop period (the sim steps with it)
  SimBackendConfig sim{};
  ReplayBackendConfig replay{};
  CvtSimBackendConfig cvt_sim{};
  // Options of backends defined elsewhere ([backend.<kind>] tables other than sim/replay),
  // values as text; the backend validates its own keys and names them in its errors.
  std::map<std::string, std::map<std::string, std::string, std::less<>>, std::less<>> options;
};

// A backend or the reason there is none.
struct BackendMade {
  std::unique_ptr<Backend> backend;
  std::string error;
};

using BackendMaker = std::function<BackendMade(const BackendConfig&)>;

// Every backend by name ("sim", "replay", …).
[[nodiscard]] const std::map<std::string, BackendMaker, std::less<>>& backend_makers();
[[nodiscard]] std::vector<std::string> backend_names();
[[nodiscard]] BackendMade make_backend(const BackendConfig& config);

// The cvt::scenarios presets by name ("start_from_standstill", …), and their names in order.
[[nodiscard]] std::optional<cvt::Scenario> cvt_scenario_by_name(std::string_view name);
[[nodiscard]] const std::vector<std::string>& cvt_scenario_names();

// ---------------------------------------------------------------------------------------------

class SimBackend final : public Backend {
 public:
  SimBackend(sim::Scenario scenario, bool loop);

  void read(BackendFrame& frame) noexcept override;
  void write(double motor_torque_nm) noexcept override;
  [[nodiscard]] BackendStatus status() const override;
  [[nodiscard]] const char* name() const noexcept override { return "sim"; }
  // Ho's lab sensor (direct 12-bit 3.3 V ADC) for the HoAdc sensor kind; none for Fan's GMM
  // sensor (a bipolar ±10 V ADC the description does not cover).
  [[nodiscard]] std::optional<flt::TorqueSensorSpec> torque_sensor() const override;

  [[nodiscard]] std::uint64_t laps() const noexcept {
    return laps_.load(std::memory_order_relaxed);
  }

 private:
  sim::Simulator pristine_;
  sim::Simulator sim_;
  bool loop_;
  std::string scenario_name_;
  std::uint64_t steps_ = 0;
  std::atomic<std::uint64_t> laps_{0};
  std::atomic<bool> finished_{false};
};

// The simulated CVT bike (drivetrain kCvt). The torque pair read()/write() is unused: no data,
// commands ignored.
class CvtSimBackend final : public Backend {
 public:
  CvtSimBackend(const cvt::Scenario& scenario, bool loop);

  void read(BackendFrame& frame) noexcept override { frame.valid = false; }
  void write(double /*motor_torque_nm*/) noexcept override {}
  void read_cvt(CvtFrame& frame) noexcept override;
  void write_cvt(const cvt::Command& command) noexcept override;
  [[nodiscard]] Drivetrain drivetrain() const noexcept override { return Drivetrain::kCvt; }
  [[nodiscard]] cvt::DrivetrainParams cvt_drivetrain() const override {
    return sim_.scenario().drivetrain;
  }
  [[nodiscard]] BackendStatus status() const override;
  [[nodiscard]] const char* name() const noexcept override { return "cvt_sim"; }

  // The simulator's truth at the end of the last step (any thread; relaxed, for tests and
  // status).
  [[nodiscard]] double bike_speed_mps() const noexcept {
    return bike_speed_mps_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] double crank_speed_rad_s() const noexcept {
    return crank_speed_rad_s_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] double cyclist_torque_nm() const noexcept {
    return cyclist_torque_nm_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] double mg2_torque_nm() const noexcept {
    return mg2_torque_nm_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t laps() const noexcept {
    return laps_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t steps() const noexcept {
    return steps_.load(std::memory_order_relaxed);
  }

 private:
  void publish_truth() noexcept;

  cvt::Simulator sim_;
  bool loop_;
  std::string scenario_name_;
  cvt::Measurement next_{};  // what the next read_cvt() returns (the last step's sensors)
  bool restarted_ = false;
  std::atomic<std::uint64_t> steps_{0};
  std::atomic<std::uint64_t> laps_{0};
  std::atomic<bool> finished_{false};
  std::atomic<double> bike_speed_mps_{0.0};
  std::atomic<double> crank_speed_rad_s_{0.0};
  std::atomic<double> cyclist_torque_nm_{0.0};
  std::atomic<double> mg2_torque_nm_{0.0};
};

// One recorded sample (SI units, as BackendFrame).
struct ReplaySample {
  double time_s = 0.0;
  double pedal_torque_nm = 0.0;
  double crank_angle_rad = 0.0;
  double cadence_rad_s = 0.0;
  double wheel_speed_mps = 0.0;
  bool brake = false;
  bool walk = false;
  // Optional raw columns (docs/daemon.md "Replay CSV"): the readings for the conditioning
  // stage. has_raw when the file has torque_adc_counts and pas_edge_count.
  bool has_raw = false;
  law::RawSensorInput raw{};
};

struct ReplayParse {
  std::vector<ReplaySample> samples;
  std::string error;  // "file:line:column (name): message" when parsing failed
};

// Parses a replay CSV. source_name is used in errors in place of a file name.
[[nodiscard]] ReplayParse parse_replay_csv(std::string_view text, std::string_view source_name);
[[nodiscard]] ReplayParse load_replay_csv(const std::filesystem::path& file);

class ReplayBackend final : public Backend {
 public:
  ReplayBackend(std::vector<ReplaySample> samples, bool realtime, bool loop, std::string source);

  void read(BackendFrame& frame) noexcept override;
  void write(double motor_torque_nm) noexcept override;
  [[nodiscard]] BackendStatus status() const override;
  [[nodiscard]] const char* name() const noexcept override { return "replay"; }

  [[nodiscard]] double last_written_nm() const noexcept {
    return last_written_nm_.load(std::memory_order_relaxed);
  }

 private:
  [[nodiscard]] double lap_duration_s() const noexcept;

  std::vector<ReplaySample> samples_;
  bool realtime_;
  bool loop_;
  std::string source_;
  std::size_t index_ = 0;
  std::int64_t start_ns_ = -1;
  double time_offset_s_ = 0.0;  // added per completed lap so backend time keeps increasing
  std::atomic<bool> finished_{false};
  std::atomic<std::uint64_t> rows_played_{0};
  std::atomic<double> last_written_nm_{0.0};
};

}  // namespace ebike::assistd
