#include "ebike/scenario/load.hpp"

#include "ebike/law/interface.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <optional>
#include <sstream>
#include <utility>

namespace ebike::scenario {

std::string LoadError::to_string() const {
  std::ostringstream os;
  os << file << ':' << line << ':' << column << ": " << (field.empty() ? "<file>" : field) << ": "
     << message;
  return os.str();
}

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string_view type_name(toml::node_type t) {
  switch (t) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    case toml::node_type::none:
      break;
  }
  return "nothing";
}

std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

std::string join(std::string_view prefix, std::string_view key) {
  std::string out(prefix);
  if (!out.empty()) out += '.';
  out += key;
  return out;
}

std::string index_field(std::string_view base, std::size_t i) {
  return std::string(base) + "[" + std::to_string(i) + "]";
}

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  bool fail(const toml::source_region& where, std::string field, std::string message) {
    if (!error_)
      error_ = LoadError{file_, where.begin.line, where.begin.column, std::move(field),
                         std::move(message)};
    return false;
  }
  [[nodiscard]] const std::optional<LoadError>& error() const { return error_; }

  bool check_keys(const toml::table& t, std::string_view prefix,
                  std::initializer_list<std::string_view> allowed) {
    for (auto&& [k, v] : t) {
      (void)v;
      if (std::find(allowed.begin(), allowed.end(), k.str()) == allowed.end()) {
        return fail(k.source(), join(prefix, k.str()), "unknown key");
      }
    }
    return true;
  }

  bool number(const toml::node& n, const std::string& field, double lo, double hi, double& out) {
    double v = 0.0;
    if (const auto* i = n.as_integer()) {
      v = static_cast<double>(i->get());
    } else if (const auto* f = n.as_floating_point()) {
      v = f->get();
    } else {
      return fail(n.source(), field, "expected a number, got " + std::string(type_name(n.type())));
    }
    if (!std::isfinite(v) || v < lo || v > hi) {
      return fail(n.source(), field,
                  "value " + num(v) + " out of range [" + num(lo) + ", " + num(hi) + "]");
    }
    out = v;
    return true;
  }

  bool opt_number(const toml::table& t, std::string_view prefix, std::string_view key, double lo,
                  double hi, double& out) {
    const toml::node* n = t.get(key);
    return n == nullptr || number(*n, join(prefix, key), lo, hi, out);
  }

  bool integer(const toml::node& n, const std::string& field, std::int64_t lo, std::int64_t hi,
               std::int64_t& out) {
    const auto* i = n.as_integer();
    if (i == nullptr)
      return fail(n.source(), field,
                  "expected an integer, got " + std::string(type_name(n.type())));
    if (i->get() < lo || i->get() > hi) {
      return fail(n.source(), field,
                  "value " + std::to_string(i->get()) + " out of range [" + std::to_string(lo) +
                      ", " + std::to_string(hi) + "]");
    }
    out = i->get();
    return true;
  }

  bool opt_int(const toml::table& t, std::string_view prefix, std::string_view key, int lo, int hi,
               int& out) {
    const toml::node* n = t.get(key);
    if (n == nullptr) return true;
    std::int64_t v = 0;
    if (!integer(*n, join(prefix, key), lo, hi, v)) return false;
    out = static_cast<int>(v);
    return true;
  }

  bool opt_string(const toml::table& t, std::string_view prefix, std::string_view key,
                  std::string& out) {
    const toml::node* n = t.get(key);
    if (n == nullptr) return true;
    const auto* s = n->as_string();
    if (s == nullptr)
      return fail(n->source(), join(prefix, key),
                  "expected a string, got " + std::string(type_name(n->type())));
    out = s->get();
    return true;
  }

  template <class E>
  bool opt_enum(const toml::table& t, std::string_view prefix, std::string_view key,
                std::initializer_list<std::pair<std::string_view, E>> names, E& out) {
    const toml::node* n = t.get(key);
    if (n == nullptr) return true;
    std::string s;
    if (!opt_string(t, prefix, key, s)) return false;
    for (const auto& [name, value] : names) {
      if (s == name) {
        out = value;
        return true;
      }
    }
    std::string allowed;
    for (const auto& nv : names) allowed += (allowed.empty() ? "" : ", ") + std::string(nv.first);
    return fail(n->source(), join(prefix, key),
                "unknown value \"" + s + "\" (expected one of: " + allowed + ")");
  }

  const toml::table* opt_table(const toml::table& t, std::string_view prefix,
                               std::string_view key) {
    const toml::node* n = t.get(key);
    if (n == nullptr) return nullptr;
    if (const auto* tt = n->as_table()) return tt;
    fail(n->source(), join(prefix, key),
         "expected a table, got " + std::string(type_name(n->type())));
    return nullptr;
  }

  // An array of [a, b] number pairs.
  bool pairs(const toml::table& t, std::string_view prefix, std::string_view key, double a_lo,
             double a_hi, double b_lo, double b_hi, std::vector<std::pair<double, double>>& out,
             const toml::node** where) {
    const toml::node* n = t.get(key);
    out.clear();
    if (n == nullptr) return true;
    *where = n;
    const std::string field = join(prefix, key);
    const auto* arr = n->as_array();
    if (arr == nullptr)
      return fail(n->source(), field,
                  "expected an array of [a, b] pairs, got " + std::string(type_name(n->type())));
    for (std::size_t i = 0; i < arr->size(); ++i) {
      const toml::node& e = *arr->get(i);
      const std::string ef = index_field(field, i);
      const auto* pair = e.as_array();
      if (pair == nullptr || pair->size() != 2)
        return fail(e.source(), ef, "expected a pair [a, b]");
      double a = 0.0;
      double b = 0.0;
      if (!number(*pair->get(0), ef, a_lo, a_hi, a) || !number(*pair->get(1), ef, b_lo, b_hi, b))
        return false;
      out.emplace_back(a, b);
    }
    return true;
  }

  bool piecewise(const toml::table& t, std::string_view prefix, std::string_view key, double x_lo,
                 double x_hi, double y_lo, double y_hi, double y_scale, sim::Piecewise& out) {
    std::vector<std::pair<double, double>> raw;
    const toml::node* where = nullptr;
    if (!pairs(t, prefix, key, x_lo, x_hi, y_lo, y_hi, raw, &where)) return false;
    if (where == nullptr) return true;
    out.points.clear();
    for (std::size_t i = 0; i < raw.size(); ++i) {
      if (i > 0 && raw[i].first < raw[i - 1].first) {
        return fail(where->as_array()->get(i)->source(), index_field(join(prefix, key), i),
                    "breakpoints must be in increasing x");
      }
      out.points.push_back(sim::Breakpoint{raw[i].first, raw[i].second * y_scale});
    }
    return true;
  }

  bool windows(const toml::table& t, std::string_view prefix, std::string_view key,
               std::vector<sim::TimeWindow>& out) {
    std::vector<std::pair<double, double>> raw;
    const toml::node* where = nullptr;
    if (!pairs(t, prefix, key, 0.0, 1e6, 0.0, 1e6, raw, &where)) return false;
    out.clear();
    for (std::size_t i = 0; i < raw.size(); ++i) {
      if (raw[i].second <= raw[i].first) {
        return fail(where->as_array()->get(i)->source(), index_field(join(prefix, key), i),
                    "window [on_s, off_s] needs off_s > on_s");
      }
      out.push_back(sim::TimeWindow{raw[i].first, raw[i].second});
    }
    return true;
  }

 private:
  std::string file_;
  std::optional<LoadError> error_;
};

template <class P>
struct DoubleField {
  std::string_view key;
  double P::*member;
  double lo;
  double hi;
};

const DoubleField<sim::BikeParams> kBikeFields[] = {
    {"rider_mass_kg", &sim::BikeParams::rider_mass_kg, 0.0, 300.0},
    {"bike_mass_kg", &sim::BikeParams::bike_mass_kg, 1.0, 200.0},
    {"wheel_radius_m", &sim::BikeParams::wheel_radius_m, 0.05, 1.0},
    {"pedal_wheel_radius_m", &sim::BikeParams::pedal_wheel_radius_m, 0.05, 1.0},
    {"wheel_inertia_kg_m2", &sim::BikeParams::wheel_inertia_kg_m2, 0.0, 10.0},
    {"pedal_wheel_inertia_kg_m2", &sim::BikeParams::pedal_wheel_inertia_kg_m2, 0.0, 10.0},
    {"crank_to_wheel_torque_ratio", &sim::BikeParams::crank_to_wheel_torque_ratio, 0.05, 5.0},
    {"gravity_mps2", &sim::BikeParams::gravity_mps2, 9.7, 9.9},
    {"tire_pressure_psi", &sim::BikeParams::tire_pressure_psi, 5.0, 150.0},
    {"static_rolling_coeff", &sim::BikeParams::static_rolling_coeff, 0.0, 0.5},
    {"dynamic_rolling_n_s_m", &sim::BikeParams::dynamic_rolling_n_s_m, 0.0, 10.0},
    {"contact_friction_coeff", &sim::BikeParams::contact_friction_coeff, 0.0, 0.5},
    {"tire_width_m", &sim::BikeParams::tire_width_m, 0.01, 0.2},
    {"tire_pressure_pa", &sim::BikeParams::tire_pressure_pa, 3e4, 1.5e6},
    {"air_density_kg_m3", &sim::BikeParams::air_density_kg_m3, 0.0, 2.0},
    {"drag_coeff", &sim::BikeParams::drag_coeff, 0.0, 3.0},
    {"frontal_area_m2", &sim::BikeParams::frontal_area_m2, 0.0, 3.0},
    {"max_brake_force_n", &sim::BikeParams::max_brake_force_n, 0.0, 5000.0},
};

const DoubleField<sim::MotorParams> kMotorFields[] = {
    {"max_torque_nm", &sim::MotorParams::max_torque_nm, 0.0, 200.0},
    {"min_torque_nm", &sim::MotorParams::min_torque_nm, -200.0, 0.0},
    {"bandwidth_rad_s", &sim::MotorParams::bandwidth_rad_s, 0.1, 1e5},
    {"max_power_w", &sim::MotorParams::max_power_w, 0.0, 1e4},
    {"efficiency", &sim::MotorParams::efficiency, 0.05, 1.0},
    {"resistance_ohm", &sim::MotorParams::resistance_ohm, 1e-3, 100.0},
    {"amplifier_gain", &sim::MotorParams::amplifier_gain, 0.1, 1000.0},
    {"torque_constant_nm_a", &sim::MotorParams::torque_constant_nm_a, 1e-3, 100.0},
    {"back_emf_v_s_rad", &sim::MotorParams::back_emf_v_s_rad, 1e-3, 100.0},
    {"rotor_inertia_kg_m2", &sim::MotorParams::rotor_inertia_kg_m2, 0.0, 10.0},
    {"viscous_friction_nm_s_rad", &sim::MotorParams::viscous_friction_nm_s_rad, 0.0, 10.0},
    {"input_min_v", &sim::MotorParams::input_min_v, -50.0, 50.0},
    {"input_max_v", &sim::MotorParams::input_max_v, -50.0, 50.0},
    {"bus_voltage_v", &sim::MotorParams::bus_voltage_v, 1.0, 200.0},
    {"hub_back_emf_v_s_rad", &sim::MotorParams::hub_back_emf_v_s_rad, 1e-3, 100.0},
};

const DoubleField<sim::RiderParams> kRiderFields[] = {
    {"mean_torque_nm", &sim::RiderParams::mean_torque_nm, 0.0, 200.0},
    {"cadence_rad_s", &sim::RiderParams::cadence_rad_s, 0.0, 25.0},
    {"initial_crank_angle_rad", &sim::RiderParams::initial_crank_angle_rad, 0.0, 2.0 * kPi},
    {"flat_power_w", &sim::RiderParams::flat_power_w, 0.0, 2000.0},
    {"uphill_power_w", &sim::RiderParams::uphill_power_w, 0.0, 2000.0},
    {"uphill_threshold_rad", &sim::RiderParams::uphill_threshold_rad, 0.0, 0.5},
    {"min_cadence_for_power_rad_s", &sim::RiderParams::min_cadence_for_power_rad_s, 0.1, 25.0},
    {"target_speed_mps", &sim::RiderParams::target_speed_mps, 0.0, 20.0},
    {"kp_nm_per_mps", &sim::RiderParams::kp_nm_per_mps, 0.0, 1000.0},
    {"ki_nm_per_m", &sim::RiderParams::ki_nm_per_m, 0.0, 1000.0},
    {"max_mean_torque_nm", &sim::RiderParams::max_mean_torque_nm, 0.0, 200.0},
    {"backpedal_cadence_rad_s", &sim::RiderParams::backpedal_cadence_rad_s, -25.0, 0.0},
};

template <class P, std::size_t N>
bool read_fields(Reader& r, const toml::table& t, std::string_view prefix,
                 const DoubleField<P> (&fields)[N], P& out) {
  for (const auto& f : fields) {
    if (!r.opt_number(t, prefix, f.key, f.lo, f.hi, out.*(f.member))) return false;
  }
  return true;
}

template <class P, std::size_t N>
bool keys_ok(Reader& r, const toml::table& t, std::string_view prefix,
             const DoubleField<P> (&fields)[N], std::initializer_list<std::string_view> extra) {
  for (auto&& [k, v] : t) {
    (void)v;
    const bool known = std::any_of(std::begin(fields), std::end(fields),
                                   [&](const auto& f) { return f.key == k.str(); }) ||
                       std::find(extra.begin(), extra.end(), k.str()) != extra.end();
    if (!known) return r.fail(k.source(), join(prefix, k.str()), "unknown key");
  }
  return true;
}

bool read_bike(Reader& r, const toml::table& root, sim::Scenario& s) {
  const toml::table* t = r.opt_table(root, "", "bike");
  if (r.error()) return false;
  if (t == nullptr) return true;  // the default preset
  if (!keys_ok(r, *t, "bike", kBikeFields, {"preset", "rolling_model", "motor"})) return false;
  if (!r.opt_string(*t, "bike", "preset", s.bike_preset)) return false;
  const auto preset = sim::bike_preset(s.bike_preset);
  if (!preset) {
    return r.fail(t->get("preset")->source(), "bike.preset",
                  "unknown preset \"" + s.bike_preset +
                      "\" (expected ho_70kg, ho_50kg, fan_giant_suede_e, chen_el168)");
  }
  s.bike = *preset;
  if (!read_fields(r, *t, "bike", kBikeFields, s.bike)) return false;
  if (!r.opt_enum<sim::RollingModel>(*t, "bike", "rolling_model",
                                     {{"ho_pressure", sim::RollingModel::HoPressure},
                                      {"static_dynamic", sim::RollingModel::StaticDynamic},
                                      {"chen_tire", sim::RollingModel::ChenTire}},
                                     s.bike.rolling_model)) {
    return false;
  }
  const toml::table* m = r.opt_table(*t, "bike", "motor");
  if (r.error()) return false;
  if (m != nullptr) {
    if (!keys_ok(r, *m, "bike.motor", kMotorFields, {"kind"})) return false;
    if (!read_fields(r, *m, "bike.motor", kMotorFields, s.bike.motor)) return false;
    if (!r.opt_enum<sim::MotorKind>(*m, "bike.motor", "kind",
                                    {{"first_order_lag", sim::MotorKind::FirstOrderLag},
                                     {"fan_voltage_drive", sim::MotorKind::FanVoltageDrive}},
                                    s.bike.motor.kind)) {
      return false;
    }
    if (s.bike.motor.input_max_v <= s.bike.motor.input_min_v) {
      const toml::node* n =
          m->get("input_max_v") != nullptr ? m->get("input_max_v") : m->get("input_min_v");
      return r.fail(n != nullptr ? n->source() : m->source(), "bike.motor.input_max_v",
                    "must exceed input_min_v");
    }
  }
  return true;
}

bool read_rider(Reader& r, const toml::table& root, sim::Scenario& s) {
  const toml::table* t = r.opt_table(root, "", "rider");
  if (r.error()) return false;
  if (t == nullptr) return true;
  if (!keys_ok(r, *t, "rider", kRiderFields, {"model", "cadence_mode", "cadence_rpm"}))
    return false;
  if (!read_fields(r, *t, "rider", kRiderFields, s.rider)) return false;
  if (const toml::node* rpm = t->get("cadence_rpm")) {
    if (t->get("cadence_rad_s") != nullptr) {
      return r.fail(rpm->source(), "rider.cadence_rpm",
                    "give either cadence_rpm or cadence_rad_s, not both");
    }
    double v = 0.0;
    if (!r.number(*rpm, "rider.cadence_rpm", 0.0, 240.0, v)) return false;
    s.rider.cadence_rad_s = v * 2.0 * kPi / 60.0;
  }
  if (!r.opt_enum<sim::RiderModel>(*t, "rider", "model",
                                   {{"rectified_sine", sim::RiderModel::RectifiedSine},
                                    {"wilberts", sim::RiderModel::Wilberts},
                                    {"fan_power_limited", sim::RiderModel::FanPowerLimited},
                                    {"hold_speed", sim::RiderModel::HoldSpeed}},
                                   s.rider.model)) {
    return false;
  }
  return r.opt_enum<sim::CadenceMode>(
      *t, "rider", "cadence_mode",
      {{"fixed", sim::CadenceMode::Fixed}, {"geared", sim::CadenceMode::Geared}},
      s.rider.cadence_mode);
}

bool read_road_wind(Reader& r, const toml::table& root, sim::Scenario& s) {
  if (const toml::table* t = r.opt_table(root, "", "road")) {
    if (!r.check_keys(*t, "road", {"axis", "slope_deg"})) return false;
    if (!r.opt_enum<sim::RoadAxis>(
            *t, "road", "axis",
            {{"distance", sim::RoadAxis::Distance}, {"time", sim::RoadAxis::Time}}, s.road.axis)) {
      return false;
    }
    if (!r.piecewise(*t, "road", "slope_deg", 0.0, 1e7, -30.0, 30.0, kPi / 180.0, s.road.slope_rad))
      return false;
  }
  if (r.error()) return false;
  if (const toml::table* t = r.opt_table(root, "", "wind")) {
    if (!r.check_keys(*t, "wind", {"headwind_mps"})) return false;
    if (!r.piecewise(*t, "wind", "headwind_mps", 0.0, 1e6, -40.0, 40.0, 1.0, s.headwind_mps))
      return false;
  }
  return !r.error();
}

bool read_events(Reader& r, const toml::table& root, sim::Scenario& s) {
  const toml::table* t = r.opt_table(root, "", "events");
  if (r.error()) return false;
  if (t == nullptr) return true;
  if (!r.check_keys(
          *t, "events",
          {"brake", "walk", "rider_pause", "backpedal", "rider_stop_s", "assist_level"})) {
    return false;
  }
  sim::Events& e = s.events;
  if (!r.windows(*t, "events", "brake", e.brake) || !r.windows(*t, "events", "walk", e.walk) ||
      !r.windows(*t, "events", "rider_pause", e.rider_pause) ||
      !r.windows(*t, "events", "backpedal", e.backpedal)) {
    return false;
  }
  if (!r.opt_number(*t, "events", "rider_stop_s", 0.0, 1e6, e.rider_stop_s)) return false;
  std::vector<std::pair<double, double>> raw;
  const toml::node* where = nullptr;
  if (!r.pairs(*t, "events", "assist_level", 0.0, 1e6, 0.0,
               static_cast<double>(ebike::law::kMaxAssistLevel), raw, &where)) {
    return false;
  }
  e.assist_level.clear();
  // pairs() has checked every entry is a two-number array; the checks below only keep the
  // optimiser's null-dereference analysis honest.
  const toml::array* entries = where != nullptr ? where->as_array() : nullptr;
  for (std::size_t i = 0; i < raw.size() && entries != nullptr; ++i) {
    const toml::node* entry = entries->get(i);
    const toml::array* pair = entry != nullptr ? entry->as_array() : nullptr;
    const toml::node* level_node = pair != nullptr ? pair->get(1) : nullptr;
    if (level_node == nullptr) return false;
    const toml::node& lvl = *level_node;
    const std::string field = index_field("events.assist_level", i);
    if (!lvl.is_integer())
      return r.fail(lvl.source(), field, "assist level must be an integer 0..5");
    if (i > 0 && raw[i].first < raw[i - 1].first)
      return r.fail(lvl.source(), field, "changes must be in time order");
    e.assist_level.push_back(
        sim::AssistChange{raw[i].first, static_cast<std::uint8_t>(raw[i].second)});
  }
  return true;
}

bool read_sensors(Reader& r, const toml::table& root, sim::Scenario& s) {
  const toml::table* t = r.opt_table(root, "", "sensors");
  if (r.error()) return false;
  if (t == nullptr) return true;
  if (!r.check_keys(
          *t, "sensors",
          {"torque", "torque_noise_v", "wheel_speed", "hall_pole_pairs", "hall_timeout_s",
           "encoder_ppr", "butterworth_cutoff_hz", "pas_pulses_per_rev", "pas_timeout_s"})) {
    return false;
  }
  sim::SensorChoice& c = s.sensors;
  return r.opt_enum<sim::TorqueSensorKind>(*t, "sensors", "torque",
                                           {{"ideal", sim::TorqueSensorKind::Ideal},
                                            {"ho_adc", sim::TorqueSensorKind::HoAdc},
                                            {"gmm", sim::TorqueSensorKind::Gmm}},
                                           c.torque) &&
         r.opt_number(*t, "sensors", "torque_noise_v", 0.0, 1.0, c.torque_noise_v) &&
         r.opt_enum<sim::WheelSpeedSensorKind>(*t, "sensors", "wheel_speed",
                                               {{"ideal", sim::WheelSpeedSensorKind::Ideal},
                                                {"hall", sim::WheelSpeedSensorKind::Hall},
                                                {"encoder", sim::WheelSpeedSensorKind::Encoder}},
                                               c.wheel_speed) &&
         r.opt_int(*t, "sensors", "hall_pole_pairs", 1, 100, c.hall_pole_pairs) &&
         r.opt_number(*t, "sensors", "hall_timeout_s", 0.01, 10.0, c.hall_timeout_s) &&
         r.opt_int(*t, "sensors", "encoder_ppr", 1, 100000, c.encoder_ppr) &&
         r.opt_number(*t, "sensors", "butterworth_cutoff_hz", 0.01, 1e4, c.butterworth_cutoff_hz) &&
         r.opt_int(*t, "sensors", "pas_pulses_per_rev", 1, 1024, c.pas_pulses_per_rev) &&
         r.opt_number(*t, "sensors", "pas_timeout_s", 0.01, 10.0, c.pas_timeout_s);
}

LoadResult parse_root(Reader& r, const toml::table& root) {
  sim::Scenario s;
  s.bike = *sim::bike_preset(s.bike_preset);
  auto failed = [&r]() { return LoadResult(*r.error()); };
  if (!r.check_keys(root, "",
                    {"name", "duration_s", "dt_s", "seed", "initial_speed_mps", "bike", "rider",
                     "road", "wind", "events", "sensors"})) {
    return failed();
  }
  std::int64_t seed = s.seed;
  if (!r.opt_string(root, "", "name", s.name) ||
      !r.opt_number(root, "", "duration_s", 1e-3, 1e5, s.duration_s) ||
      !r.opt_number(root, "", "dt_s", 1e-5, 0.1, s.dt_s) ||
      !r.opt_number(root, "", "initial_speed_mps", 0.0, 20.0, s.initial_speed_mps)) {
    return failed();
  }
  if (const toml::node* n = root.get("seed")) {
    if (!r.integer(*n, "seed", 0, std::numeric_limits<std::uint32_t>::max(), seed)) return failed();
    s.seed = static_cast<std::uint32_t>(seed);
  }
  if (!read_bike(r, root, s) || !read_rider(r, root, s) || !read_road_wind(r, root, s) ||
      !read_events(r, root, s) || !read_sensors(r, root, s)) {
    return failed();
  }
  // The filter's cut-off must sit below Nyquist of the tick.
  if (s.sensors.butterworth_cutoff_hz >= 0.5 / s.dt_s) {
    const toml::table* t = root.get_as<toml::table>("sensors");
    const toml::node* n = t != nullptr ? t->get("butterworth_cutoff_hz") : nullptr;
    r.fail(n != nullptr ? n->source() : root.source(), "sensors.butterworth_cutoff_hz",
           "must be below the Nyquist frequency 0.5/dt_s = " + num(0.5 / s.dt_s) + " Hz");
    return failed();
  }
  return s;
}

}  // namespace

LoadResult parse_scenario(std::string_view toml_text, std::string_view source_name) {
  Reader r{std::string(source_name)};
  toml::table root;
  try {
    root = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    r.fail(e.source(), "", std::string(e.description()));
    return *r.error();
  }
  return parse_root(r, root);
}

LoadResult load_scenario_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return LoadError{path.string(), 0, 0, "", "cannot open file"};
  std::ostringstream buf;
  buf << in.rdbuf();
  return parse_scenario(buf.str(), path.string());
}

}  // namespace ebike::scenario
