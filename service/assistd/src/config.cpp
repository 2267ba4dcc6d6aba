#include "ebike/assistd/config.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <iomanip>
#include <limits>
#include <optional>
#include <sstream>
#include <utility>
#include <vector>

namespace ebike::assistd {

std::string ConfigError::to_string() const {
  std::ostringstream os;
  os << file << ':' << line << ':' << column << ": " << (key.empty() ? "<file>" : key) << ": "
     << message;
  return os.str();
}

namespace {

using LimiterParams = law::LimiterParams<flt::Numerics>;

// The limiter's numeric fields by their TOML key (the field names of law::LimiterParams).
const std::vector<std::pair<std::string_view, double LimiterParams::*>>& limiter_fields() {
  static const std::vector<std::pair<std::string_view, double LimiterParams::*>> fields = {
      {"fade_band_mps", &LimiterParams::fade_band_mps},
      {"cadence_threshold_rad_s", &LimiterParams::cadence_threshold_rad_s},
      {"start_torque_nm", &LimiterParams::start_torque_nm},
      {"torque_start_max_speed_mps", &LimiterParams::torque_start_max_speed_mps},
      {"cutoff_ramp_s", &LimiterParams::cutoff_ramp_s},
      {"cutoff_distance_m", &LimiterParams::cutoff_distance_m},
      {"rise_rate_nm_s", &LimiterParams::rise_rate_nm_s},
      {"fall_rate_nm_s", &LimiterParams::fall_rate_nm_s},
      {"walk_max_speed_mps", &LimiterParams::walk_max_speed_mps},
      {"walk_fade_band_mps", &LimiterParams::walk_fade_band_mps},
      {"walk_max_torque_nm", &LimiterParams::walk_max_torque_nm},
      {"max_torque_nm", &LimiterParams::max_torque_nm},
      {"max_power_w", &LimiterParams::max_power_w},
      {"wheel_radius_m", &LimiterParams::wheel_radius_m},
      {"max_pedal_torque_nm", &LimiterParams::max_pedal_torque_nm},
      {"max_cadence_rad_s", &LimiterParams::max_cadence_rad_s},
      {"max_wheel_speed_mps", &LimiterParams::max_wheel_speed_mps},
      {"max_dt_s", &LimiterParams::max_dt_s},
      {"max_command_nm", &LimiterParams::max_command_nm},
      {"max_estimate_torque_nm", &LimiterParams::max_estimate_torque_nm},
      {"max_estimate_gradient_rad", &LimiterParams::max_estimate_gradient_rad},
  };
  return fields;
}

// [cvt.limiter]: the CVT limiter's keys (the field names of cvt::CvtLimiterParams) with the range
// each is checked against when parsed. Why these ranges (docs/daemon.md "[cvt.limiter] keys"):
// physical bounds of the seed 002 bike (MG1's 4000 rpm no-load speed, MG2's 750 W rating), the
// 28 mph of the fastest speed profile (the profile in force is checked by validate()), and the
// fixed core's Q formats, which the parameters must fit so that a saturated word still reads as
// out of range (the products of the fault range are checked by validate()).
struct CvtLimiterField {
  std::string_view key;
  double cvt::CvtLimiterParams::*member;
  double min_value;
  double max_value;
};

// The fastest speed profile's cut-off, 28 mph (law::SpeedProfile::kUsClass3_28mph).
constexpr double kFastestProfileMps = 28.0 * 0.44704;
// MG1's no-load speed, 4000 rpm, and stall torque (ebike/cvt/plant.hpp Mg1Params): it cannot
// turn faster nor push harder.
constexpr double kMg1NoLoadRadS = 418.87902047863906;
constexpr double kMg1StallNm = 12.0;

const std::vector<CvtLimiterField>& cvt_limiter_fields() {
  using P = cvt::CvtLimiterParams;
  static const std::vector<CvtLimiterField> fields = {
      {"assist_cutoff_speed_mps", &P::assist_cutoff_speed_mps, 0.5, kFastestProfileMps},
      // 1 / band is a Q5_26 word in the fixed limiter (< 32 per m/s): band > 0.031 m/s.
      {"cutoff_fade_mps", &P::cutoff_fade_mps, 0.05, kFastestProfileMps},
      {"mg2_max_torque_nm", &P::mg2_max_torque_nm, 0.1, 100.0},
      {"mg2_max_power_w", &P::mg2_max_power_w, 1.0, 750.0},
      {"mg2_max_rate_nm_s", &P::mg2_max_rate_nm_s, 1.0, 1e5},
      {"mg1_max_speed_rad_s", &P::mg1_max_speed_rad_s, 1.0, kMg1NoLoadRadS},
      {"mg1_max_accel_rad_s2", &P::mg1_max_accel_rad_s2, 1.0, 1e6},
      // Up to the acceptance bound for the crank to stop (500 ms, Deruyter).
      {"safe_stop_time_s", &P::safe_stop_time_s, 0.01, 0.5},
      // MG1 torque caps: up to MG1's stall torque (a cap above it changes nothing). The safe
      // mode's drive power: up to EN 15194's rated 250 W (safe mode must not drive more than
      // assist may).
      {"mg1_max_torque_nm", &P::mg1_max_torque_nm, 0.1, kMg1StallNm},
      {"safe_drive_power_w", &P::safe_drive_power_w, 1.0, 250.0},
      {"mg1_safe_stop_torque_nm", &P::mg1_safe_stop_torque_nm, 0.0, kMg1StallNm},
      {"fault_range_factor", &P::fault_range_factor, 1.0, 10.0},
      // Q8_23 speeds (< 256) with room for a saturated word to stay implausible.
      {"max_bike_speed_mps", &P::max_bike_speed_mps, 1.0, 100.0},
      {"max_wheel_speed_rad_s", &P::max_wheel_speed_rad_s, 1.0, 200.0},
  };
  return fields;
}

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  bool fail(const toml::source_region& where, std::string key, std::string message) {
    if (!error_)
      error_ = ConfigError{file_, where.begin.line, where.begin.column, std::move(key),
                           std::move(message)};
    return false;
  }
  [[nodiscard]] bool failed() const { return error_.has_value(); }
  [[nodiscard]] ConfigError error() const { return *error_; }

  // Visits every key of `table`; `on_key` returns false for an unknown key.
  void keys(const toml::table& table, const std::string& prefix,
            const std::function<bool(const std::string& key, const std::string& path,
                                     const toml::node& node)>& on_key) {
    for (auto&& [k, v] : table) {
      if (failed()) return;
      const std::string key(k.str());
      const std::string path = prefix.empty() ? key : prefix + "." + key;
      if (!on_key(key, path, v) && !failed()) fail(k.source(), path, "unknown key");
    }
  }

  const toml::table* table(const toml::node& node, const std::string& path) {
    if (const auto* t = node.as_table()) return t;
    fail(node.source(), path, "must be a table");
    return nullptr;
  }

  bool boolean(const toml::node& node, const std::string& path, bool& out) {
    if (const auto b = node.value_exact<bool>()) {
      out = *b;
      return true;
    }
    return fail(node.source(), path, "must be a boolean");
  }

  bool string(const toml::node& node, const std::string& path, std::string& out) {
    if (const auto s = node.value_exact<std::string>()) {
      out = *s;
      return true;
    }
    return fail(node.source(), path, "must be a string");
  }

  bool path(const toml::node& node, const std::string& key_path, std::filesystem::path& out) {
    std::string s;
    if (!string(node, key_path, s)) return false;
    out = s;
    return true;
  }

  // Integers and floats are both numbers here.
  bool number(const toml::node& node, const std::string& path, double& out, double min_value,
              double max_value) {
    std::optional<double> v;
    if (const auto i = node.value_exact<std::int64_t>()) v = static_cast<double>(*i);
    if (const auto f = node.value_exact<double>()) v = *f;
    if (!v) return fail(node.source(), path, "must be a number");
    if (!std::isfinite(*v) || *v < min_value || *v > max_value) {
      std::ostringstream os;
      os << "must be in [" << min_value << ", " << max_value << "], found " << *v;
      return fail(node.source(), path, os.str());
    }
    out = *v;
    return true;
  }

  template <class Int>
  bool integer(const toml::node& node, const std::string& path, Int& out, std::int64_t min_value,
               std::int64_t max_value) {
    const auto i = node.value_exact<std::int64_t>();
    if (!i) return fail(node.source(), path, "must be an integer");
    if (*i < min_value || *i > max_value) {
      return fail(node.source(), path,
                  "must be in [" + std::to_string(min_value) + ", " + std::to_string(max_value) +
                      "], found " + std::to_string(*i));
    }
    out = static_cast<Int>(*i);
    return true;
  }

 private:
  std::string file_;
  std::optional<ConfigError> error_;
};

constexpr double kInf = std::numeric_limits<double>::infinity();

void read_daemon(Reader& r, const toml::table& t, DaemonConfig& c) {
  r.keys(t, "daemon", [&](const std::string& key, const std::string& path, const toml::node& v) {
    if (key == "plugin_dir") return r.path(v, path, c.plugin_dir), true;
    if (key == "socket") return r.path(v, path, c.socket), true;
    if (key == "duration_s") return r.number(v, path, c.duration_s, 0.0, 1e9), true;
    return false;
  });
}

void read_strategy(Reader& r, const toml::table& t, DaemonConfig& c) {
  r.keys(t, "strategy", [&](const std::string& key, const std::string& path, const toml::node& v) {
    if (key == "name") return r.string(v, path, c.strategy), true;
    if (key == "fallback") return r.string(v, path, c.fallback), true;
    if (key == "numeric") {
      std::string s;
      if (r.string(v, path, s)) {
        const auto n = parse_numeric(s);
        if (!n)
          r.fail(v.source(), path, "must be \"float\" or \"fixed\", found \"" + s + "\"");
        else
          c.loop.numeric = *n;
      }
      return true;
    }
    if (key == "assist_level")
      return r.integer(v, path, c.loop.assist_level, 0, law::kMaxAssistLevel), true;
    if (key == "params") {
      if (const auto* params = r.table(v, path)) {
        r.keys(*params, path,
               [&](const std::string& name, const std::string& ppath, const toml::node& pv) {
                 double value = 0.0;
                 // Ranges are the plugin's: checked when the instance is created (errors name them).
                 if (r.number(pv, ppath, value, -kInf, kInf)) c.strategy_params[name] = value;
                 return true;
               });
      }
      return true;
    }
    return false;
  });
}

void read_loop(Reader& r, const toml::table& t, DaemonConfig& c) {
  r.keys(t, "loop", [&](const std::string& key, const std::string& path, const toml::node& v) {
    if (key == "period_us") return r.integer(v, path, c.loop.period_us, 100, 50'000), true;
    if (key == "overrun_limit") return r.integer(v, path, c.loop.overrun_limit, 1, 1000), true;
    if (key == "sched_fifo") return r.boolean(v, path, c.loop.sched_fifo), true;
    if (key == "rt_priority") return r.integer(v, path, c.loop.rt_priority, 1, 99), true;
    if (key == "lock_memory") return r.boolean(v, path, c.loop.lock_memory), true;
    return false;
  });
}

void read_backend(Reader& r, const toml::table& t, DaemonConfig& c) {
  r.keys(t, "backend", [&](const std::string& key, const std::string& path, const toml::node& v) {
    if (key == "kind") return r.string(v, path, c.backend.kind), true;
    if (key == "sim") {
      if (const auto* s = r.table(v, path)) {
        r.keys(*s, path, [&](const std::string& k, const std::string& p, const toml::node& n) {
          if (k == "scenario") return r.path(n, p, c.backend.sim.scenario_file), true;
          if (k == "loop") return r.boolean(n, p, c.backend.sim.loop), true;
          if (k == "duration_s") return r.number(n, p, c.backend.sim.duration_s, 0.0, 1e9), true;
          return false;
        });
      }
      return true;
    }
    if (key == "cvt_sim") {
      if (const auto* s = r.table(v, path)) {
        r.keys(*s, path, [&](const std::string& k, const std::string& p, const toml::node& n) {
          if (k == "scenario") {
            std::string name;
            if (r.string(n, p, name)) {
              if (!cvt_scenario_by_name(name)) {
                std::string known;
                for (const auto& x : cvt_scenario_names()) known += (known.empty() ? "" : ", ") + x;
                r.fail(n.source(), p, "unknown scenario \"" + name + "\" (known: " + known + ")");
              } else {
                c.backend.cvt_sim.scenario = name;
              }
            }
            return true;
          }
          if (k == "loop") return r.boolean(n, p, c.backend.cvt_sim.loop), true;
          if (k == "duration_s")
            return r.number(n, p, c.backend.cvt_sim.duration_s, 0.0, 1e9), true;
          if (k == "mg2_fitted") return r.boolean(n, p, c.backend.cvt_sim.mg2_fitted), true;
          return false;
        });
      }
      return true;
    }
    if (key == "replay") {
      if (const auto* s = r.table(v, path)) {
        r.keys(*s, path, [&](const std::string& k, const std::string& p, const toml::node& n) {
          if (k == "file") return r.path(n, p, c.backend.replay.file), true;
          if (k == "realtime") return r.boolean(n, p, c.backend.replay.realtime), true;
          if (k == "loop") return r.boolean(n, p, c.backend.replay.loop), true;
          return false;
        });
      }
      return true;
    }
    // Any other table belongs to a backend registered in backend_makers() (the link): its
    // values are passed as text and that backend checks its own keys.
    if (backend_makers().count(key) == 0) return false;
    if (const auto* s = r.table(v, path)) {
      auto& options = c.backend.options[key];
      for (auto&& [k, n] : *s) {
        std::ostringstream os;
        if (const auto str = n.value_exact<std::string>())
          os << *str;
        else if (const auto i = n.value_exact<std::int64_t>())
          os << *i;
        else if (const auto f = n.value_exact<double>())
          os << *f;
        else if (const auto b = n.value_exact<bool>())
          os << (*b ? "true" : "false");
        else {
          r.fail(n.source(), path + "." + std::string(k.str()),
                 "must be a string, number or boolean");
          return true;
        }
        options[std::string(k.str())] = os.str();
      }
    }
    return true;
  });
}

// The limiter's necessary condition on the stop torque (cvt::crank_stop_time_s, docs/cvt-control.md
// "The stop torque's lower bound"), reported at the key that set it. Run after every table is
// read: the window the limiter runs is safe_stop_time_s in whole ticks of loop.period_us
// (cvt::stop_window_s), and [loop] may come after [cvt]. Evaluated at the torque the window
// applies, min(mg1_safe_stop_torque_nm, mg1_max_torque_nm), for the seed 002 bike (the
// backend's drivetrain; the limiter checks the same rule again when it is built).
void check_cvt_stop_torque(Reader& r, const toml::table& root, const DaemonConfig& c) {
  const cvt::CvtLimiterParams& p = c.loop.cvt_limiter;
  const double period_s = static_cast<double>(c.loop.period_us) * 1e-6;
  // A window shorter than a tick has its own message (validate()).
  if (!(p.safe_stop_time_s >= period_s)) return;
  const cvt::DrivetrainParams d{};
  const double window_s = cvt::stop_window_s(p.safe_stop_time_s, period_s);
  const bool clipped = p.mg1_max_torque_nm < p.mg1_safe_stop_torque_nm;
  const double applied_nm = clipped ? p.mg1_max_torque_nm : p.mg1_safe_stop_torque_nm;
  const double stop_s = cvt::crank_stop_time_s(d, applied_nm, cvt::kSafeStopCadenceRadS);
  if (stop_s <= window_s) return;
  // The least torque, rounded UP to the printed 1e-3 N·m (and one more step should the rounded
  // value still miss by a rounding), so that the printed value is itself accepted.
  double least_nm = std::ceil(cvt::least_stop_torque_nm(d, window_s) * 1e3) / 1e3;
  if (cvt::crank_stop_time_s(d, least_nm, cvt::kSafeStopCadenceRadS) > window_s) least_nm += 1e-3;
  const auto ticks = cvt::stop_window_ticks(p.safe_stop_time_s, period_s);
  std::ostringstream os;
  os << "cannot stop a crank at 130 rpm within the stop window of " << window_s * 1e3 << " ms ("
     << ticks << " ticks of loop.period_us) below " << std::fixed << std::setprecision(3)
     << least_nm << std::defaultfloat << std::setprecision(6)
     << " N·m: " << (clipped ? "min(mg1_safe_stop_torque_nm, mg1_max_torque_nm) = " : "")
     << applied_nm << " N·m takes " << stop_s * 1e3
     << " ms (a necessary condition; the stop also depends on the safe target's ramp, see "
        "docs/cvt-control.md)";
  const toml::node* limiter = root.at_path("cvt.limiter").node();
  const toml::table* l = limiter != nullptr ? limiter->as_table() : nullptr;
  // The key that set the failing value: the applied torque's, else the window's, else the tick's.
  for (const char* key :
       {clipped ? "mg1_max_torque_nm" : "mg1_safe_stop_torque_nm", "safe_stop_time_s"}) {
    if (const toml::node* n = l != nullptr ? l->get(key) : nullptr) {
      r.fail(n->source(), std::string("cvt.limiter.") + key, os.str());
      return;
    }
  }
  const toml::node* period = root.at_path("loop.period_us").node();
  r.fail(period != nullptr ? period->source() : toml::source_region{},
         period != nullptr ? "loop.period_us" : "cvt.limiter", os.str());
}

// [cvt]: the CVT drivetrain's loop stages. [cvt.estimator] scheme = the EKF's discretisation;
// [cvt.limiter] = the CVT limiter's parameters (cross-key rules: validate()).
void read_cvt(Reader& r, const toml::table& t, DaemonConfig& c) {
  r.keys(t, "cvt", [&](const std::string& key, const std::string& path, const toml::node& v) {
    if (key == "limiter") {
      if (const auto* l = r.table(v, path)) {
        r.keys(*l, path, [&](const std::string& k, const std::string& p, const toml::node& n) {
          for (const CvtLimiterField& f : cvt_limiter_fields()) {
            if (k == f.key)
              return r.number(n, p, c.loop.cvt_limiter.*(f.member), f.min_value, f.max_value), true;
          }
          return false;
        });
      }
      return true;
    }
    if (key != "estimator") return false;
    if (const auto* e = r.table(v, path)) {
      r.keys(*e, path, [&](const std::string& k, const std::string& p, const toml::node& n) {
        if (k != "scheme") return false;
        std::string name;
        if (r.string(n, p, name)) {
          const auto scheme = parse_scheme(name);
          if (!scheme)
            r.fail(n.source(), p,
                   "must be \"explicit_euler\", \"implicit_euler\", \"tustin\" or \"zoh\", "
                   "found \"" +
                       name + "\"");
          else
            c.loop.cvt_scheme = *scheme;
        }
        return true;
      });
    }
    return true;
  });
}

void read_telemetry(Reader& r, const toml::table& t, DaemonConfig& c) {
  r.keys(t, "telemetry", [&](const std::string& key, const std::string& path, const toml::node& v) {
    if (key == "csv") return r.path(v, path, c.telemetry_csv), true;
    if (key == "ring_capacity") {
      if (r.integer(v, path, c.loop.telemetry_capacity, 64, 1 << 24) &&
          (c.loop.telemetry_capacity & (c.loop.telemetry_capacity - 1)) != 0)
        r.fail(v.source(), path, "must be a power of two");
      return true;
    }
    if (key == "subscriber_capacity")
      return r.integer(v, path, c.subscriber_capacity, 1, 1 << 24), true;
    return false;
  });
}

void read_limiter(Reader& r, const toml::table& t, DaemonConfig& c) {
  r.keys(t, "limiter", [&](const std::string& key, const std::string& path, const toml::node& v) {
    if (key == "speed_profile") {
      std::string s;
      if (r.string(v, path, s)) {
        if (s == "en15194_25kmh")
          c.loop.limiter.speed_profile = law::SpeedProfile::kEn15194_25kmh;
        else if (s == "us_class1_20mph")
          c.loop.limiter.speed_profile = law::SpeedProfile::kUsClass1_20mph;
        else if (s == "us_class3_28mph")
          c.loop.limiter.speed_profile = law::SpeedProfile::kUsClass3_28mph;
        else
          r.fail(v.source(), path,
                 "must be \"en15194_25kmh\", \"us_class1_20mph\" or \"us_class3_28mph\"");
      }
      return true;
    }
    if (key == "torque_start_enabled")
      return r.boolean(v, path, c.loop.limiter.torque_start_enabled), true;
    for (const auto& [name, member] : limiter_fields()) {
      // Ranges: the limiter's own validation (kBadConfig) is the authority; here only the sign.
      if (key == name) return r.number(v, path, c.loop.limiter.*member, 0.0, 1e6), true;
    }
    return false;
  });
}

// [conditioning.torque_sensor]: volts at the sensor, the ADC front end, an optional
// calibration table. `preset` (if given) is applied before the other keys, whatever their
// order in the file.
void read_torque_sensor(Reader& r, const toml::table& t, const std::string& prefix,
                        DaemonConfig& c) {
  flt::TorqueSensorSpec& s = c.torque_sensor;
  c.torque_sensor_set = true;
  if (const toml::node* preset = t.get("preset")) {
    std::string name;
    if (r.string(*preset, prefix + ".preset", name)) {
      if (name == "product")
        s = flt::product_torque_sensor();
      else if (name == "ho_lab")
        s = flt::ho_lab_torque_sensor();
      else
        r.fail(preset->source(), prefix + ".preset", "must be \"product\" or \"ho_lab\"");
    }
  }
  r.keys(t, prefix, [&](const std::string& key, const std::string& path, const toml::node& v) {
    if (key == "preset") return true;
    if (key == "zero_v") return r.number(v, path, s.zero_v, 0.0, 30.0), true;
    if (key == "gain_v_per_nm") return r.number(v, path, s.gain_v_per_nm, 1e-6, 10.0), true;
    if (key == "max_torque_nm") return r.number(v, path, s.max_torque_nm, 1.0, 1000.0), true;
    if (key == "open_below_v") return r.number(v, path, s.open_below_v, 0.0, 30.0), true;
    if (key == "short_above_v") return r.number(v, path, s.short_above_v, 0.0, 30.0), true;
    if (key == "zero_tolerance_v") return r.number(v, path, s.zero_tolerance_v, 0.0, 5.0), true;
    if (key == "drift_band_nm") return r.number(v, path, s.drift_band_nm, 0.0, 20.0), true;
    if (key == "drift_rate_nm_s") return r.number(v, path, s.drift_rate_nm_s, 0.0, 10.0), true;
    if (key == "adc_bits") return r.integer(v, path, s.adc_bits, 8, 16), true;
    if (key == "adc_ref_v") return r.number(v, path, s.adc_ref_v, 0.1, 30.0), true;
    if (key == "front_end_gain") return r.number(v, path, s.front_end_gain, 1e-3, 1.0), true;
    if (key == "calibration") {
      // [[volts, N·m], ...]: 2..8 points, the first at 0 N·m.
      const toml::array* points = v.as_array();
      if (points == nullptr || points->size() < 2 || points->size() > law::kMaxCalibrationPoints) {
        r.fail(v.source(), path, "must be an array of 2..8 [volts, N·m] pairs");
        return true;
      }
      s.calibration = {};
      s.calibration_points = static_cast<std::uint8_t>(points->size());
      for (std::size_t i = 0; i < points->size(); ++i) {
        const toml::node& pn = *points->get(i);
        const toml::array* pair = pn.as_array();
        const std::string ppath = path + "[" + std::to_string(i) + "]";
        if (pair == nullptr || pair->size() != 2) {
          r.fail(pn.source(), ppath, "must be a [volts, N·m] pair");
          return true;
        }
        if (!r.number(*pair->get(0), ppath, s.calibration[i].volts, 0.0, 30.0) ||
            !r.number(*pair->get(1), ppath, s.calibration[i].torque_nm, 0.0, 1000.0))
          return true;
      }
      return true;
    }
    return false;
  });
  if (r.failed()) return;
  if (const char* why = flt::torque_sensor_error(s)) r.fail(t.source(), prefix, why);
}

void read_conditioning(Reader& r, const toml::table& t, DaemonConfig& c) {
  law::ConditioningParams<flt::Numerics>& p = c.loop.conditioning;
  r.keys(t, "conditioning",
         [&](const std::string& key, const std::string& path, const toml::node& v) {
           const auto integer = [&](auto& field, std::int64_t lo, std::int64_t hi) {
             r.integer(v, path, field, lo, hi);
             return true;
           };
           const auto number = [&](double& field, double lo, double hi) {
             r.number(v, path, field, lo, hi);
             return true;
           };
           constexpr std::int64_t kMaxMs = 600'000;  // 10 min: longer is a typo
           if (key == "enabled") return r.boolean(v, path, c.loop.conditioning_enabled), true;
           if (key == "torque_sensor") {
             if (const auto* ts = r.table(v, path)) read_torque_sensor(r, *ts, path, c);
             return true;
           }
           // Torque sensor timing and filter.
           if (key == "electrical_set_ms") return integer(p.electrical_set_ms, 1, 1000);
           if (key == "electrical_clear_ms") return integer(p.electrical_clear_ms, 0, kMaxMs);
           if (key == "zero_learn_ms") return integer(p.zero_learn_ms, 10, 10'000);
           if (key == "drift_quiet_ms") return integer(p.drift_quiet_ms, 0, kMaxMs);
           if (key == "filter_tau_us") return integer(p.filter_tau_us, 0, 1'000'000);
           // Torque plausibility.
           if (key == "stuck_torque_nm") return number(p.stuck_torque_nm, 0.1, 200.0);
           if (key == "no_cadence_ms") return integer(p.no_cadence_ms, 100, kMaxMs);
           if (key == "stuck_ripple_nm") return number(p.stuck_ripple_nm, 0.01, 100.0);
           if (key == "stuck_turns") return integer(p.stuck_turns, 1, 255);
           // PAS.
           if (key == "pas_edges_per_rev") return integer(p.pas_edges_per_rev, 1, 65535);
           if (key == "pas_trust_edges") return integer(p.pas_trust_edges, 1, 255);
           if (key == "pas_rate_edges")
             return integer(p.pas_rate_edges, 1, law::EdgeTracker::kRing - 1);
           if (key == "pas_stop_floor_ms") return integer(p.pas_stop_floor_ms, 0, 10'000);
           if (key == "pas_stop_max_ms") return integer(p.pas_stop_max_ms, 1, 10'000);
           if (key == "pas_stop_period_factor") return integer(p.pas_stop_period_factor, 1, 255);
           if (key == "pas_stop_distance_m") return number(p.pas_stop_distance_m, 0.01, 100.0);
           if (key == "vibration_clear_ms") return integer(p.vibration_clear_ms, 0, kMaxMs);
           // Wheel.
           if (key == "wheel_source") {
             std::string name;
             if (r.string(v, path, name)) {
               if (name == "hall")
                 p.wheel_source = law::WheelSource::kHall;
               else if (name == "encoder")
                 p.wheel_source = law::WheelSource::kEncoder;
               else
                 r.fail(v.source(), path, "must be \"hall\" or \"encoder\"");
             }
             return true;
           }
           if (key == "wheel_edges_per_rev") return integer(p.wheel_edges_per_rev, 1, 65535);
           if (key == "wheel_radius_m") return number(p.wheel_radius_m, 0.05, 2.0);
           if (key == "wheel_rate_edges")
             return integer(p.wheel_rate_edges, 1, law::EdgeTracker::kRing - 1);
           if (key == "wheel_stop_max_ms") return integer(p.wheel_stop_max_ms, 1, 10'000);
           if (key == "wheel_stop_period_factor")
             return integer(p.wheel_stop_period_factor, 1, 255);
           if (key == "max_accel_mps2") return number(p.max_accel_mps2, 0.1, 200.0);
           if (key == "jump_margin_mps") return number(p.jump_margin_mps, 0.0, 50.0);
           if (key == "jump_accept_after") return integer(p.jump_accept_after, 1, 255);
           if (key == "wheel_lost_ms") return integer(p.wheel_lost_ms, 1, kMaxMs);
           if (key == "wheel_lost_torque_nm") return number(p.wheel_lost_torque_nm, 0.1, 200.0);
           if (key == "wheel_clear_ms") return integer(p.wheel_clear_ms, 0, kMaxMs);
           if (key == "hall_invalid_set_ms") return integer(p.hall_invalid_set_ms, 1, 10'000);
           if (key == "limp_scale") return number(p.limp_scale, 0.0, 1.0);
           if (key == "max_wheel_per_crank") return number(p.max_wheel_per_crank, 0.1, 20.0);
           if (key == "info_clear_ms") return integer(p.info_clear_ms, 0, kMaxMs);
           // Crank angle.
           if (key == "crank_interpolate") return r.boolean(v, path, p.crank_interpolate), true;
           if (key == "crank_abs_counts_per_rev")
             return integer(p.crank_abs_counts_per_rev, 0, 65535);
           if (key == "crank_abs_zero_counts") return integer(p.crank_abs_zero_counts, 0, 65535);
           return false;
         });
}

// [cvt.limiter]'s cross-key rules, then the limiter's own verdict on the set as the loop builds
// it (the backend's drivetrain is known only at start-up: the default seed 002 bike's here).
std::string validate_cvt_limiter(const DaemonConfig& c) {
  const cvt::CvtLimiterParams& p = c.loop.cvt_limiter;
  // The torque limiter's profile is the market's rule; the CVT cut-off must not exceed it.
  const double profile_mps =
      law::profile_speed_limit_mps<flt::Numerics>(c.loop.limiter.speed_profile);
  std::ostringstream os;
  if (p.assist_cutoff_speed_mps > profile_mps) {
    os << "cvt.limiter.assist_cutoff_speed_mps: " << p.assist_cutoff_speed_mps
       << " m/s is above the limiter.speed_profile cut-off (" << profile_mps << " m/s)";
    return os.str();
  }
  if (p.cutoff_fade_mps >= p.assist_cutoff_speed_mps)
    return "cvt.limiter.cutoff_fade_mps: must be below cvt.limiter.assist_cutoff_speed_mps";
  if (p.mg1_safe_stop_torque_nm > p.mg1_max_torque_nm)
    return "cvt.limiter.mg1_safe_stop_torque_nm: must not exceed cvt.limiter.mg1_max_torque_nm "
           "(the cap the stop torque is clipped to)";
  // Safe mode must not drive more than assist may (docs/cvt-control.md "MG1 torque cap").
  if (p.safe_drive_power_w > p.mg2_max_power_w)
    return "cvt.limiter.safe_drive_power_w: must not exceed cvt.limiter.mg2_max_power_w (safe "
           "mode may not drive harder than assist)";
  if (p.max_bike_speed_mps <= p.assist_cutoff_speed_mps)
    return "cvt.limiter.max_bike_speed_mps: must be above cvt.limiter.assist_cutoff_speed_mps "
           "(a legal speed would read as an implausible estimate)";
  const double period_s = static_cast<double>(c.loop.period_us) * 1e-6;
  if (p.safe_stop_time_s < period_s)
    return "cvt.limiter.safe_stop_time_s: shorter than one loop period (loop.period_us)";
  // The fixed limiter compares commands against fault_range_factor x bound in the command's Q
  // format; a NaN arrives as the saturated word (+max), which must lie beyond that fault range:
  // MG2 Q8_23 (< 256 N·m), MG1 Q12_19 (< 4096 rad/s).
  if (p.fault_range_factor * p.mg2_max_torque_nm >= 256.0)
    return "cvt.limiter.fault_range_factor: fault_range_factor x mg2_max_torque_nm must be below "
           "256 N·m (the fixed core's Q8_23 range)";
  if (p.fault_range_factor * p.mg1_max_speed_rad_s >= 4096.0)
    return "cvt.limiter.fault_range_factor: fault_range_factor x mg1_max_speed_rad_s must be "
           "below 4096 rad/s (the fixed core's Q12_19 range)";
  cvt::CvtLimiterParams as_built = p;
  as_built.drivetrain = cvt::DrivetrainParams{};
  as_built.dt_s = period_s;
  if (cvt::CvtLimiter(as_built).latched())
    return "cvt.limiter: the parameter set is rejected by the CVT limiter (docs/cvt-control.md "
           "\"CVT safety limiter\")";
  return {};
}

}  // namespace

ConfigResult parse_config(std::string_view toml_text, std::string_view source_name) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    return ConfigError{std::string(source_name),
                       e.source().begin.line,
                       e.source().begin.column,
                       {},
                       std::string(e.description())};
  }
  DaemonConfig config;
  Reader r{std::string(source_name)};
  r.keys(root, "", [&](const std::string& key, const std::string& path, const toml::node& v) {
    const toml::table* t = nullptr;
    if (key != "daemon" && key != "strategy" && key != "loop" && key != "backend" &&
        key != "telemetry" && key != "limiter" && key != "conditioning" && key != "cvt")
      return false;
    t = r.table(v, path);
    if (t == nullptr) return true;
    if (key == "daemon")
      read_daemon(r, *t, config);
    else if (key == "strategy")
      read_strategy(r, *t, config);
    else if (key == "loop")
      read_loop(r, *t, config);
    else if (key == "backend")
      read_backend(r, *t, config);
    else if (key == "telemetry")
      read_telemetry(r, *t, config);
    else if (key == "conditioning")
      read_conditioning(r, *t, config);
    else if (key == "cvt")
      read_cvt(r, *t, config);
    else
      read_limiter(r, *t, config);
    return true;
  });
  if (!r.failed()) check_cvt_stop_torque(r, root, config);
  if (r.failed()) return r.error();
  return config;
}

ConfigResult load_config_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return ConfigError{path.string(), 0, 0, {}, "cannot open the file"};
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return parse_config(buffer.str(), path.string());
}

std::string validate(const DaemonConfig& c) {
  if (c.loop.period_us < 100 || c.loop.period_us > 50'000)
    return "loop.period_us: must be in [100, 50000]";
  if (static_cast<double>(c.loop.period_us) * 1e-6 > c.loop.limiter.max_dt_s)
    return "loop.period_us: longer than limiter.max_dt_s (the limiter would reject every tick)";
  if (c.strategy.empty()) return "strategy.name: must not be empty";
  if (c.fallback.empty()) return "strategy.fallback: must not be empty";
  if (backend_makers().count(c.backend.kind) == 0) {
    std::string known;
    for (const auto& n : backend_names()) known += (known.empty() ? "" : ", ") + n;
    return "backend.kind: unknown backend \"" + c.backend.kind + "\" (known: " + known + ")";
  }
  if (c.backend.kind == "cvt_sim" && !cvt_scenario_by_name(c.backend.cvt_sim.scenario))
    return "backend.cvt_sim.scenario: unknown scenario \"" + c.backend.cvt_sim.scenario + "\"";
  // The fixed-point EKF has its exact ZOH only in an EBIKE_FIXED_CVT_ZOH build (it runs Tustin
  // otherwise, ebike/fixed/cvt/ekf.hpp): asking it for ZOH is then an error, not a substitution.
  if (c.backend.kind == "cvt_sim" && c.loop.numeric == Numeric::kFixed &&
      c.loop.cvt_scheme == cvt::Discretisation::kZoh && !fixed::cvt::kZohIsExact)
    return "cvt.estimator.scheme: this build's fixed-point estimator has no matrix exponential "
           "(zoh needs EBIKE_FIXED_CVT_ZOH=ON); use tustin, its (1,1) Pade approximant, or "
           "explicit_euler / implicit_euler";
  if (c.backend.kind == "replay" && c.backend.replay.file.empty())
    return "backend.replay.file: required for the replay backend";
  if (std::string error = validate_cvt_limiter(c); !error.empty()) return error;
  // The conditioning parameters as the stage will see them (the backend's own sensor is only
  // known once it exists: Daemon::start resolves again with it).
  law::ConditioningParams<flt::Numerics> conditioning;
  if (std::string error = resolve_conditioning(c, std::nullopt, conditioning); !error.empty())
    return error;
  return {};
}

std::string resolve_conditioning(const DaemonConfig& c,
                                 const std::optional<flt::TorqueSensorSpec>& backend_sensor,
                                 law::ConditioningParams<flt::Numerics>& out) {
  out = c.loop.conditioning;
  const flt::TorqueSensorSpec spec =
      c.torque_sensor_set ? c.torque_sensor : backend_sensor.value_or(flt::product_torque_sensor());
  if (const char* why = flt::torque_sensor_error(spec))
    return std::string("conditioning.torque_sensor: ") + why;
  flt::apply_torque_sensor(spec, out);
  if (out.crank_abs_counts_per_rev != 0 &&
      out.crank_abs_zero_counts >= out.crank_abs_counts_per_rev)
    return "conditioning.crank_abs_zero_counts: must be below "
           "conditioning.crank_abs_counts_per_rev";
  if (out.pas_stop_floor_ms > out.pas_stop_max_ms)
    return "conditioning.pas_stop_floor_ms: must not exceed conditioning.pas_stop_max_ms";
  if (!flt::conditioning_params_valid(out))
    return "conditioning: the parameter set is rejected by the stage (docs/daemon.md lists the "
           "rules)";
  return {};
}

}  // namespace ebike::assistd
