#include "ebike/assistd/backends.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <ctime>
#include <fstream>
#include <sstream>

#include "ebike/link/link_backend.hpp"
#include "ebike/scenario/load.hpp"

namespace ebike::assistd {

namespace {

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

BackendMade make_sim(const BackendConfig& config) {
  sim::Scenario scenario;
  if (config.sim.scenario_file.empty()) {
    scenario = sim::ho_30s_30cpm_scenario();
  } else {
    const scenario::LoadResult loaded = scenario::load_scenario_file(config.sim.scenario_file);
    if (!loaded.ok()) return {nullptr, "backend.sim.scenario: " + loaded.error().to_string()};
    scenario = loaded.scenario();
  }
  if (config.sim.duration_s < 0.0 || !std::isfinite(config.sim.duration_s))
    return {nullptr, "backend.sim.duration_s: must be a finite value >= 0"};
  if (config.sim.duration_s > 0.0) scenario.duration_s = config.sim.duration_s;
  // The simulated bike advances by exactly one loop period per tick.
  scenario.dt_s = static_cast<double>(config.period_us) * 1e-6;
  return {std::make_unique<SimBackend>(std::move(scenario), config.sim.loop), {}};
}

BackendMade make_replay(const BackendConfig& config) {
  if (config.replay.file.empty())
    return {nullptr, "backend.replay.file: required for the replay backend"};
  ReplayParse parsed = load_replay_csv(config.replay.file);
  if (!parsed.error.empty()) return {nullptr, "backend.replay.file: " + parsed.error};
  return {std::make_unique<ReplayBackend>(std::move(parsed.samples), config.replay.realtime,
                                          config.replay.loop, config.replay.file.string()),
          {}};
}

BackendMade make_cvt_sim(const BackendConfig& config) {
  std::optional<cvt::Scenario> scenario = cvt_scenario_by_name(config.cvt_sim.scenario);
  if (!scenario) {
    std::string known;
    for (const auto& n : cvt_scenario_names()) known += (known.empty() ? "" : ", ") + n;
    return {nullptr, "backend.cvt_sim.scenario: unknown scenario \"" + config.cvt_sim.scenario +
                         "\" (known: " + known + ")"};
  }
  if (config.cvt_sim.duration_s < 0.0 || !std::isfinite(config.cvt_sim.duration_s))
    return {nullptr, "backend.cvt_sim.duration_s: must be a finite value >= 0"};
  if (config.cvt_sim.duration_s > 0.0) scenario->duration_s = config.cvt_sim.duration_s;
  scenario->drivetrain.mg2_fitted = config.cvt_sim.mg2_fitted;
  // One loop period per tick, as the sim backend.
  scenario->dt_s = static_cast<double>(config.period_us) * 1e-6;
  return {std::make_unique<CvtSimBackend>(*scenario, config.cvt_sim.loop), {}};
}

// [backend.link]: transport = "spidev" | "unix"; device, speed_hz, mode (spidev);
// socket (unix: a simulated motor controller, ebike-link-peer); reply_timeout_fraction.
BackendMade make_link(const BackendConfig& config) {
  link::LinkConfig link_config;
  link_config.period_s = static_cast<double>(config.period_us) * 1e-6;
  const auto options_it = config.options.find("link");
  if (options_it != config.options.end()) {
    for (const auto& [key, text] : options_it->second) {
      const std::string where = "backend.link." + key;
      auto number = [&](double lo, double hi, double& out) -> std::string {
        const char* first = text.data();
        const char* last = first + text.size();
        const auto [ptr, ec] = std::from_chars(first, last, out);
        if (ec != std::errc{} || ptr != last || !(out >= lo && out <= hi)) {
          return where + ": \"" + text + "\" must be a number in [" + std::to_string(lo) + ", " +
                 std::to_string(hi) + "]";
        }
        return {};
      };
      std::string error;
      double value = 0.0;
      if (key == "transport") {
        if (text == "spidev")
          link_config.transport = link::LinkTransportKind::Spidev;
        else if (text == "unix")
          link_config.transport = link::LinkTransportKind::UnixSocket;
        else
          error = where + ": \"" + text + "\" is not a transport (spidev, unix)";
      } else if (key == "device") {
        link_config.spidev.path = text;
      } else if (key == "socket") {
        link_config.socket_path = text;
      } else if (key == "speed_hz") {
        error = number(1e3, 1e8, value);
        link_config.spidev.speed_hz = static_cast<std::uint32_t>(value);
      } else if (key == "mode") {
        error = number(0.0, 3.0, value);
        link_config.spidev.mode = static_cast<std::uint8_t>(value);
      } else if (key == "reply_timeout_fraction") {
        error = number(0.01, 1.0, value);
        link_config.reply_timeout_fraction = value;
      } else {
        error = where +
                ": unknown key (transport, device, speed_hz, mode, socket, reply_timeout_fraction)";
      }
      if (!error.empty()) return {nullptr, error};
    }
  }
  if (link_config.transport == link::LinkTransportKind::UnixSocket &&
      link_config.socket_path.empty()) {
    return {nullptr, "backend.link.socket: required for transport = \"unix\""};
  }
  std::string error;
  auto backend = link::make_link_backend(link_config, error);
  if (!backend) return {nullptr, "backend.link: " + error};
  return {std::move(backend), {}};
}

}  // namespace

const std::map<std::string, BackendMaker, std::less<>>& backend_makers() {
  // The one place that knows every backend.
  static const std::map<std::string, BackendMaker, std::less<>> makers = {
      {"sim", make_sim},
      {"replay", make_replay},
      {"link", make_link},
      {"cvt_sim", make_cvt_sim},
  };
  return makers;
}

std::vector<std::string> backend_names() {
  std::vector<std::string> names;
  for (const auto& [name, maker] : backend_makers()) names.push_back(name);
  return names;
}

BackendMade make_backend(const BackendConfig& config) {
  const auto& makers = backend_makers();
  const auto it = makers.find(config.kind);
  if (it == makers.end()) {
    std::string known;
    for (const auto& name : backend_names()) known += (known.empty() ? "" : ", ") + name;
    return {nullptr,
            "backend.kind: unknown backend \"" + config.kind + "\" (known: " + known + ")"};
  }
  return it->second(config);
}

const std::vector<std::string>& cvt_scenario_names() {
  static const std::vector<std::string> names = {"start_from_standstill", "stop_pedalling_at_speed",
                                                 "standstill_foot_on_pedal", "backpedal_at_speed",
                                                 "uphill_constant"};
  return names;
}

std::optional<cvt::Scenario> cvt_scenario_by_name(std::string_view name) {
  namespace s = cvt::scenarios;
  if (name == "start_from_standstill") return s::start_from_standstill();
  if (name == "stop_pedalling_at_speed") return s::stop_pedalling_at_speed();
  if (name == "standstill_foot_on_pedal") return s::standstill_foot_on_pedal();
  if (name == "backpedal_at_speed") return s::backpedal_at_speed();
  if (name == "uphill_constant") return s::uphill_constant();
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// CvtSimBackend

CvtSimBackend::CvtSimBackend(const cvt::Scenario& scenario, bool loop)
    : sim_(scenario), loop_(loop), scenario_name_(scenario.name) {
  next_ = sim_.initial_measurement();
  publish_truth();
}

void CvtSimBackend::publish_truth() noexcept {
  const cvt::Truth& t = sim_.truth();
  bike_speed_mps_.store(t.bike_speed_mps, std::memory_order_relaxed);
  crank_speed_rad_s_.store(t.crank_speed_rad_s, std::memory_order_relaxed);
  cyclist_torque_nm_.store(t.cyclist_torque_nm, std::memory_order_relaxed);
  mg2_torque_nm_.store(t.mg2_torque_nm, std::memory_order_relaxed);
}

void CvtSimBackend::read_cvt(CvtFrame& frame) noexcept {
  const std::uint64_t steps = steps_.load(std::memory_order_relaxed);
  frame.time_us =
      static_cast<std::uint64_t>(static_cast<double>(steps) * sim_.scenario().dt_s * 1e6);
  frame.measurement = next_;
  frame.brake = sim_.truth().brake_force_n > 0.0;
  frame.valid = !finished_.load(std::memory_order_relaxed);
  frame.restarted = restarted_;
  restarted_ = false;
}

void CvtSimBackend::write_cvt(const cvt::Command& command) noexcept {
  if (finished_.load(std::memory_order_relaxed)) return;
  // The simulator sanitises the command itself (no NaN or unbounded value comes out); the MG1
  // torque cap (mg1_torque_limit_nm) goes through to the plant's MG1 speed loop.
  next_ = sim_.step(command).measurement;
  steps_.store(steps_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  publish_truth();
  if (sim_.finished()) {
    if (loop_) {
      sim_.reset();
      next_ = sim_.initial_measurement();
      restarted_ = true;
      laps_.store(laps_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    } else {
      finished_.store(true, std::memory_order_relaxed);
    }
  }
}

BackendStatus CvtSimBackend::status() const {
  BackendStatus s;
  s.ok = true;
  s.finished = finished_.load(std::memory_order_relaxed);
  std::ostringstream d;
  d << "simulated CVT bike (seed 002), scenario " << scenario_name_
    << (loop_ ? " (looping, lap " : " (lap ") << laps_.load(std::memory_order_relaxed) + 1
    << "), MG2 " << (sim_.scenario().drivetrain.mg2_fitted ? "fitted" : "not fitted")
    << ", true bike speed " << bike_speed_mps() << " m/s";
  s.description = d.str();
  return s;
}

// ---------------------------------------------------------------------------------------------
// SimBackend

SimBackend::SimBackend(sim::Scenario scenario, bool loop)
    : pristine_(scenario), sim_(scenario), loop_(loop), scenario_name_(scenario.name) {}

void SimBackend::read(BackendFrame& frame) noexcept {
  const sim::SensorFrame s = sim_.sense();
  frame.time_us =
      static_cast<std::uint64_t>(static_cast<double>(steps_) * sim_.scenario().dt_s * 1e6);
  frame.pedal_torque_nm = s.pedal_torque_nm;
  frame.crank_angle_rad = s.crank_angle_rad;
  frame.cadence_rad_s = s.cadence_rad_s;
  frame.wheel_speed_mps = s.wheel_speed_mps;
  frame.brake = s.brake;
  frame.walk = s.walk;
  frame.valid = !finished_.load(std::memory_order_relaxed);
  // The raw sensor readings as the simulated sensors produce them; the stage's thresholds come
  // from the same sensor description (torque_sensor()).
  frame.has_raw = true;
  frame.raw.dt_us = static_cast<std::uint32_t>(std::lround(s.dt_s * 1e6));
  frame.raw.torque_adc_counts =
      static_cast<std::uint16_t>(std::min<std::uint32_t>(s.torque_adc_counts, 0xFFFFu));
  frame.raw.pas_edge_count = static_cast<std::int32_t>(s.pas_edge_count);
  frame.raw.hall_sector = static_cast<std::uint8_t>(s.hall_sector);
  frame.raw.encoder_count = static_cast<std::int32_t>(s.encoder_count);
  frame.raw.assist_level = s.assist_level;
  frame.raw.brake = s.brake;
  frame.raw.walk = s.walk;
}

void SimBackend::write(double motor_torque_nm) noexcept {
  if (finished_.load(std::memory_order_relaxed)) return;
  sim_.step(motor_torque_nm);
  ++steps_;
  if (sim_.done()) {
    if (loop_) {
      // Same-sized containers: the copy reuses the existing storage (the allocation test of
      // tests/daemon runs through laps).
      sim_ = pristine_;
      laps_.store(laps_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    } else {
      finished_.store(true, std::memory_order_relaxed);
    }
  }
}

std::optional<flt::TorqueSensorSpec> SimBackend::torque_sensor() const {
  if (pristine_.scenario().sensors.torque != sim::TorqueSensorKind::HoAdc) return std::nullopt;
  return flt::ho_lab_torque_sensor();
}

BackendStatus SimBackend::status() const {
  BackendStatus s;
  s.ok = true;
  s.finished = finished_.load(std::memory_order_relaxed);
  std::ostringstream d;
  d << "simulated bike, scenario " << scenario_name_ << (loop_ ? " (looping, lap " : " (lap ")
    << laps_.load(std::memory_order_relaxed) + 1 << ")";
  s.description = d.str();
  return s;
}

// ---------------------------------------------------------------------------------------------
// Replay CSV

namespace {

constexpr std::size_t kRequiredReplayColumns = 7;
// The required SI columns, then the optional raw ones (integers, the MCU's units).
constexpr std::array<std::string_view, 12> kReplayColumns = {
    "time_s",        "pedal_torque_nm",   "crank_angle_rad",
    "cadence_rad_s", "wheel_speed_mps",   "brake",
    "walk",          "torque_adc_counts", "pas_edge_count",
    "hall_sector",   "encoder_count",     "crank_abs_counts"};
enum RawColumn : std::size_t {
  kTorqueAdc = 7,
  kPasEdges = 8,
  kHallSector = 9,
  kEncoder = 10,
  kCrankAbs = 11,
};
// Ranges of the raw columns (inclusive); hall_sector 255 = an invalid code (000/111).
constexpr std::array<std::pair<double, double>, 5> kRawRanges = {{
    {0.0, 65535.0},
    {-2147483648.0, 2147483647.0},
    {0.0, 255.0},
    {-2147483648.0, 2147483647.0},
    {0.0, 65535.0},
}};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_commas(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

std::string where(std::string_view source, std::size_t line, std::size_t column,
                  std::string_view name) {
  std::ostringstream o;
  o << source << ':' << line << ':' << column;
  if (!name.empty()) o << " (" << name << ')';
  o << ": ";
  return o.str();
}

}  // namespace

ReplayParse parse_replay_csv(std::string_view text, std::string_view source_name) {
  ReplayParse out;
  std::array<int, kReplayColumns.size()> index_of{};  // column position of each known name
  index_of.fill(-1);
  std::vector<std::string_view> header;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  bool have_header = false;
  double last_time_s = -INFINITY;
  while (pos <= text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::string_view raw =
        text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
    pos = nl == std::string_view::npos ? text.size() + 1 : nl + 1;
    ++line_no;
    const std::string_view line = trim(raw);
    if (line.empty() || line.front() == '#') continue;
    const std::vector<std::string_view> fields = split_commas(line);
    if (!have_header) {
      header = fields;
      for (std::size_t c = 0; c < fields.size(); ++c) {
        std::size_t k = 0;
        while (k < kReplayColumns.size() && kReplayColumns[k] != fields[c]) ++k;
        if (k == kReplayColumns.size()) {
          out.error =
              where(source_name, line_no, c + 1, fields[c]) +
              "unknown column (expected: time_s, "
              "pedal_torque_nm, crank_angle_rad, cadence_rad_s, wheel_speed_mps, brake, walk; "
              "optional raw: torque_adc_counts, pas_edge_count, hall_sector, encoder_count, "
              "crank_abs_counts)";
          return out;
        }
        if (index_of[k] >= 0) {
          out.error = where(source_name, line_no, c + 1, fields[c]) + "duplicate column";
          return out;
        }
        index_of[k] = static_cast<int>(c);
      }
      for (std::size_t k = 0; k < kRequiredReplayColumns; ++k) {
        if (index_of[k] < 0) {
          out.error =
              where(source_name, line_no, 0, kReplayColumns[k]) + "missing column in the header";
          return out;
        }
      }
      // Raw readings: any raw column makes the file a raw one, which then needs the torque
      // ADC, the PAS counter and a wheel signal (Hall sector or encoder).
      bool any_raw = false;
      for (std::size_t k = kRequiredReplayColumns; k < kReplayColumns.size(); ++k)
        any_raw = any_raw || index_of[k] >= 0;
      if (any_raw) {
        for (const std::size_t k : {std::size_t{kTorqueAdc}, std::size_t{kPasEdges}}) {
          if (index_of[k] < 0) {
            out.error = where(source_name, line_no, 0, kReplayColumns[k]) +
                        "missing column: a file with raw columns needs torque_adc_counts and "
                        "pas_edge_count";
            return out;
          }
        }
        if (index_of[kHallSector] < 0 && index_of[kEncoder] < 0) {
          out.error = where(source_name, line_no, 0, "hall_sector") +
                      "missing column: a file with raw columns needs hall_sector or "
                      "encoder_count";
          return out;
        }
      }
      have_header = true;
      continue;
    }
    if (fields.size() != header.size()) {
      out.error = where(source_name, line_no, std::min(fields.size(), header.size()) + 1, "") +
                  "expected " + std::to_string(header.size()) + " fields, found " +
                  std::to_string(fields.size());
      return out;
    }
    std::array<double, kReplayColumns.size()> values{};
    for (std::size_t k = 0; k < kReplayColumns.size(); ++k) {
      if (index_of[k] < 0) continue;  // an absent optional column
      const auto c = static_cast<std::size_t>(index_of[k]);
      const std::string_view f = fields[c];
      double v = 0.0;
      const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
      if (f.empty() || ec != std::errc{} || end != f.data() + f.size() || !std::isfinite(v)) {
        out.error = where(source_name, line_no, c + 1, kReplayColumns[k]) +
                    "not a finite number: \"" + std::string(f) + "\"";
        return out;
      }
      if ((k == 5 || k == 6) && v != 0.0 && v != 1.0) {
        out.error = where(source_name, line_no, c + 1, kReplayColumns[k]) +
                    "must be 0 or 1, found \"" + std::string(f) + "\"";
        return out;
      }
      if (k >= kRequiredReplayColumns) {
        const auto [lo, hi] = kRawRanges[k - kRequiredReplayColumns];
        if (v != std::floor(v) || v < lo || v > hi || (k == kHallSector && v > 5.0 && v != 255.0)) {
          out.error = where(source_name, line_no, c + 1, kReplayColumns[k]) +
                      (k == kHallSector ? "must be a sector 0..5 or 255 (invalid code)"
                                        : "must be an integer in [" + std::to_string(lo) + ", " +
                                              std::to_string(hi) + "]") +
                      ", found \"" + std::string(f) + "\"";
          return out;
        }
      }
      values[k] = v;
    }
    if (values[0] <= last_time_s) {
      out.error = where(source_name, line_no, static_cast<std::size_t>(index_of[0]) + 1, "time_s") +
                  "time must increase from row to row";
      return out;
    }
    last_time_s = values[0];
    ReplaySample sample{values[0], values[1],        values[2],       values[3],
                        values[4], values[5] != 0.0, values[6] != 0.0};
    if (index_of[kTorqueAdc] >= 0) {
      sample.has_raw = true;
      law::RawSensorInput& r = sample.raw;
      r.torque_adc_counts = static_cast<std::uint16_t>(values[kTorqueAdc]);
      r.pas_edge_count = static_cast<std::int32_t>(values[kPasEdges]);
      r.hall_sector = index_of[kHallSector] >= 0 ? static_cast<std::uint8_t>(values[kHallSector])
                                                 : law::kNoHallSector;
      r.encoder_count = static_cast<std::int32_t>(values[kEncoder]);
      r.crank_abs_counts = static_cast<std::uint16_t>(values[kCrankAbs]);
      r.brake = sample.brake;
      r.walk = sample.walk;
    }
    out.samples.push_back(sample);
  }
  if (!have_header) {
    out.error = where(source_name, line_no, 0, "") + "no header line";
    return out;
  }
  if (out.samples.empty())
    out.error = where(source_name, line_no, 0, "") + "no samples after the header";
  return out;
}

ReplayParse load_replay_csv(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    ReplayParse out;
    out.error = file.string() + ":0:0: cannot open the file";
    return out;
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return parse_replay_csv(buffer.str(), file.string());
}

// ---------------------------------------------------------------------------------------------
// ReplayBackend

ReplayBackend::ReplayBackend(std::vector<ReplaySample> samples, bool realtime, bool loop,
                             std::string source)
    : samples_(std::move(samples)), realtime_(realtime), loop_(loop), source_(std::move(source)) {}

double ReplayBackend::lap_duration_s() const noexcept {
  // One lap is the recording plus one mean sample interval, so the first row of the next lap
  // comes one interval after the last row of this one.
  const double span_s = samples_.back().time_s - samples_.front().time_s;
  return samples_.size() > 1 ? span_s + span_s / static_cast<double>(samples_.size() - 1) : 1e-3;
}

void ReplayBackend::read(BackendFrame& frame) noexcept {
  if (samples_.empty() || finished_.load(std::memory_order_relaxed)) {
    frame.valid = false;
    return;
  }
  if (realtime_) {
    const std::int64_t now_ns = monotonic_ns();
    if (start_ns_ < 0) start_ns_ = now_ns;
    const double elapsed_s =
        static_cast<double>(now_ns - start_ns_) * 1e-9 + samples_.front().time_s;
    // Forward only: the latest sample whose time has come.
    while (index_ + 1 < samples_.size() && samples_[index_ + 1].time_s <= elapsed_s) ++index_;
    if (index_ + 1 == samples_.size() && elapsed_s > samples_.back().time_s) {
      if (loop_) {
        time_offset_s_ += lap_duration_s();
        start_ns_ = now_ns;
        index_ = 0;
      } else {
        finished_.store(true, std::memory_order_relaxed);
      }
    }
  }
  const ReplaySample& s = samples_[index_];
  frame.time_us = static_cast<std::uint64_t>((s.time_s + time_offset_s_) * 1e6);
  frame.pedal_torque_nm = s.pedal_torque_nm;
  frame.crank_angle_rad = s.crank_angle_rad;
  frame.cadence_rad_s = s.cadence_rad_s;
  frame.wheel_speed_mps = s.wheel_speed_mps;
  frame.brake = s.brake;
  frame.walk = s.walk;
  frame.valid = true;
  frame.has_raw = s.has_raw;
  frame.raw = s.raw;  // dt_us and assist_level are the loop's (it overrides them)
  rows_played_.store(rows_played_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  if (!realtime_) {
    // One row per tick.
    if (++index_ == samples_.size()) {
      if (loop_) {
        time_offset_s_ += lap_duration_s();
        index_ = 0;
      } else {
        index_ = samples_.size() - 1;
        finished_.store(true, std::memory_order_relaxed);
      }
    }
  }
}

void ReplayBackend::write(double motor_torque_nm) noexcept {
  // A recording cannot react to the motor: the command is kept for status and tests only.
  last_written_nm_.store(motor_torque_nm, std::memory_order_relaxed);
}

BackendStatus ReplayBackend::status() const {
  BackendStatus s;
  s.ok = true;
  s.finished = finished_.load(std::memory_order_relaxed);
  std::ostringstream d;
  d << "replay of " << source_ << " (" << samples_.size() << " rows, "
    << (realtime_ ? "real time" : "one row per tick") << (loop_ ? ", looping" : "") << "), "
    << rows_played_.load(std::memory_order_relaxed) << " ticks played";
  s.description = d.str();
  return s;
}

}  // namespace ebike::assistd
