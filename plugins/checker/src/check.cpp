#include "ebike/plugincheck/check.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <optional>
#include <system_error>
#include <utility>
#include <variant>

#include "ebike/cvt/drivetrain.hpp"
#include "ebike/cvt/ekf.hpp"
#include "ebike/cvt/simulator.hpp"
#include "ebike/fixed/host/cvt_control_convert.hpp"
#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/host/limiter_convert.hpp"
#include "ebike/fixed/safety_limiter.hpp"
#include "ebike/float/safety_limiter.hpp"
#include "ebike/harness/law_tolerance.hpp"
#include "ebike/harness/run.hpp"
#include "ebike/plugin/builtin/law_params.hpp"
#include "ebike/scenario/load.hpp"

namespace ebike::plugincheck {

namespace fs = std::filesystem;
using pluginhost::Numeric;
using pluginhost::StepStatus;

struct PluginChain::Limiters {
  std::optional<flt::SafetyLimiter> float_limiter;
  std::optional<fixed::SafetyLimiter> fixed_limiter;
};

PluginChain::PluginChain(std::unique_ptr<pluginhost::StrategyInstance> instance,
                         const law::LimiterParams<flt::Numerics>& limiter)
    : instance_(std::move(instance)), limiters_(std::make_unique<Limiters>()) {
  if (instance_->numeric() == Numeric::kFloat) {
    limiters_->float_limiter.emplace(limiter);
  } else {
    limiters_->fixed_limiter.emplace(fixed::host::to_fixed(limiter));
  }
}

PluginChain::~PluginChain() = default;

harness::ChainOutput PluginChain::step(const law::AssistInput<flt::Numerics>& in) {
  if (limiters_->float_limiter) {
    law::AssistCommand<flt::Numerics> cmd{};
    if (instance_->step(in, cmd) != StepStatus::kOk) ++faults_;
    const auto limited = limiters_->float_limiter->step(in, cmd);
    return {cmd.motor_torque_nm, limited.motor_torque_nm, limited.faults, limited.state};
  }
  const law::AssistInput<fixed::Numerics> q_in = fixed::host::to_fixed(in);
  law::AssistCommand<fixed::Numerics> cmd{};
  if (instance_->step(q_in, cmd) != StepStatus::kOk) ++faults_;
  const auto limited = fixed::host::to_float(limiters_->fixed_limiter->step(q_in, cmd));
  return {fixed::host::to_double(cmd).motor_torque_nm, limited.motor_torque_nm, limited.faults,
          limited.state};
}

void PluginChain::rider_reset() {
  if (limiters_->float_limiter) limiters_->float_limiter->rider_reset();
  if (limiters_->fixed_limiter) limiters_->fixed_limiter->rider_reset();
}

std::string_view PluginChain::law_name() const { return instance_->info().name; }

harness::NumericKind PluginChain::numeric() const {
  return instance_->numeric() == Numeric::kFloat ? harness::NumericKind::Float
                                                 : harness::NumericKind::Fixed;
}

CvtTolerance cvt_tolerance(std::size_t ticks) noexcept {
  // Half an LSB of each format of ebike/fixed/cvt/control.hpp, in its unit.
  constexpr double h8 = 0x1p-24;   // Q8_23
  constexpr double h12 = 0x1p-20;  // Q12_19
  constexpr double h5 = 0x1p-27;   // Q5_26
  constexpr double h6 = 0x1p-26;   // Q6_25
  constexpr double h0 = 0x1p-32;   // Q0_31
  constexpr double h1 = 0x1p-31;   // Q1_30
  constexpr double h16 = 0x1p-16;  // Q16_15
  // The domain: the law's plausibility bounds (beyond them both numerics hold MG1 and zero
  // MG2) and the extremes of the plugin's ranges (cvt_cadence.hpp).
  constexpr double v_max = 30.0, wheel_max = 100.0, crank_max = 50.0, torque_max = 250.0;
  constexpr double omega_opt_max = 20.0, span_min = 0.1, threshold_max = 50.0;
  constexpr double support_max = 4.0, regen_max = 4.0, rate_max = 4000.0;
  constexpr double level_scale_max = 5.0 / 3.0, internal_mg2_max = 3.0 * 80.0;
  const ebike::cvt::DrivetrainParams d{};
  const ebike::cvt::CadenceControlParams law{};
  const double willis_crank = d.k_ring_crank / (d.rho * d.k_mg1_sun);
  const double k_ind = d.k_mg1_sun * d.rho / d.k_ring_crank;
  const double g = (1.0 + d.rho) / d.k_ring_crank;
  const double mg1_sat = law.mg1_speed_saturation * law.mg1_max_speed_rad_s;

  // MG1, the terms of docs/cvt-control.md "Equivalence tolerance" at their largest.
  const double d_cv = h1 + v_max * h5;
  // The envelope sum offset + max is cast to Q9_22 (the held envelopes within 2^-22,
  // docs/cvt-control.md): that error crosses C_T's slope 1 / span too.
  const double d_ct = h1 + (torque_max + threshold_max) * h5 + (h8 + 0x1p-22) / span_min;
  const double e_req = omega_opt_max * (d_cv + d_ct + h1) + 2.0 * h8;
  const double c_normal = (wheel_max + crank_max) * h5 + 2.0 * h12;
  const double e_normal = willis_crank * e_req + c_normal;
  // Guard: T_req <= T_stall on the linear branch; the power branch P / T_req is the smaller
  // one only for T_req >= P / w_max.
  const double d_ind = torque_max * h0 + h8;
  const double d_req = d_ind / law.step_through_target + k_ind * torque_max * h1 + h8;
  const double e_lin = law.mg1_max_speed_rad_s * (d_req / law.mg1_stall_torque_nm + 2.0 * h1 +
                                                  law.mg1_stall_torque_nm * h1) +
                       2.0 * h12;
  const double t_pow = d.mg1_rated_power_w / law.mg1_max_speed_rad_s;
  const double e_pow = d.mg1_rated_power_w / (t_pow * t_pow) * d_req + h16 / t_pow + h12;
  const double e_guard = std::max(e_lin, e_pow);
  // After a guard / saturation / dead-zone tick the limiter state is back-calculated from the
  // MG1 target; the next normal tick maps it back through willis_crank (willis_crank · k = 1).
  const double c_back = wheel_max * h5 + mg1_sat * h0 + 2.0 * 0x1p-22 + h6;
  const double e_after_guard = willis_crank * c_back + e_guard + c_normal;
  // A ramp adds half an LSB of the Q6_25 step per tick, at most every tick of the ride.
  const double mg1 =
      std::max(e_normal, e_after_guard) + static_cast<double>(ticks) * willis_crank * h6;

  // MG2: the forward, backward and hold branches (f_s^d = 0, tau = 50 ms: the rate term is
  // the quantisation of f_s^d times the bounded rate), then the level scale and the cap.
  const double gt = g * torque_max;
  const double e_w = torque_max * h5 + h12;
  const double forward =
      gt * (2.0 * h5 + h6 * support_max) + support_max * e_w + 2.0 * h12 + rate_max * h5;
  const double backward =
      gt * (h5 + v_max * h5 + 2.0 * h1) + regen_max * e_w + 3.0 * h12 + rate_max * h5;
  const double hold = e_w + 2.0 * h12;
  const double law_mg2 = std::max({forward, backward, hold}) + h8;
  const double mg2 = level_scale_max * law_mg2 + internal_mg2_max * h1 + h8 + (h12 + h8);
  return CvtTolerance{mg1, mg2};
}

TorqueTolerance default_tolerance(std::string_view name) noexcept {
  // A candidate only: check_plugin grants it after the identity check (see check.hpp).
  const std::optional<double> law = harness::law_tolerance_nm(name);
  if (!law) return TorqueTolerance{};
  return TorqueTolerance{*law, *law + harness::kLimiterToleranceNm, true, {}};
}

bool CheckReport::passed() const noexcept {
  if (!errors.empty() || scenarios.empty()) return false;
  return std::all_of(scenarios.begin(), scenarios.end(),
                     [&](const ScenarioResult& s) { return s.passed(tolerance); });
}

std::vector<fs::path> scenario_files(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().extension() == ".toml") files.push_back(it->path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

namespace {

// The multiple of 2^-15 nearest to v inside [lo, hi] (the range's own ends may not be
// multiples: then the nearest multiple inside).
double snap(double v, double lo, double hi) {
  constexpr double kStep = 1.0 / 32768.0;
  double s = std::round(v / kStep) * kStep;
  if (s > hi) s = std::floor(hi / kStep) * kStep;
  if (s < lo) s = std::ceil(lo / kStep) * kStep;
  return s >= lo && s <= hi ? s : v;  // a range narrower than one step: keep the value
}

void track(double& max_error, std::size_t* worst, std::size_t tick, double a, double b) {
  const double e = std::abs(a - b);
  if (std::isnan(e) || e > max_error) {
    max_error = std::isnan(e) ? std::numeric_limits<double>::infinity() : e;
    if (worst != nullptr) *worst = tick;
  }
}

// The AssistParams a plugin of the built-in law catalog computes with for these values; nullopt
// when a name is not a parameter of the catalog (then it cannot be a built-in law's plugin).
std::optional<law::AssistParams<flt::Numerics>> catalog_params(
    const std::map<std::string, double, std::less<>>& values) {
  law::AssistParams<flt::Numerics> p = flt::default_assist_params();
  for (const auto& [name, v] : values) {
    const auto spec = std::find_if(builtin::kCatalog.begin(), builtin::kCatalog.end(),
                                   [&](const builtin::ParamSpec& c) { return c.name == name; });
    if (spec == builtin::kCatalog.end()) return std::nullopt;
    spec->set(p, v);
  }
  return p;
}

// Bit for bit: a plugin that is the core law computes the same IEEE doubles / Q words.
bool same_bits(double a, double b) noexcept {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

bool in_range(double torque_nm, double rated_nm, double tolerance_nm) {
  return std::isfinite(torque_nm) && torque_nm >= -tolerance_nm &&
         torque_nm <= rated_nm + tolerance_nm;
}

}  // namespace

std::map<std::string, double, std::less<>> plugin_params(const pluginhost::PluginInfo& info,
                                                         const sim::Scenario& scenario,
                                                         const CheckOptions& options) {
  const harness::ChainConfig bike =
      harness::configure_for(scenario, harness::default_chain_config());
  const std::map<std::string_view, double> from_bike{
      {"rated_torque_nm", bike.law_params.rated_torque_nm},
      {"ct_torque_nm", bike.law_params.ct_torque_nm},
      {"wheel_radius_m", bike.law_params.wheel_radius_m},
      {"drivetrain_ratio", bike.law_params.drivetrain_ratio}};
  std::map<std::string, double, std::less<>> values;
  for (const pluginhost::ParamInfo& p : info.params) {
    double v = p.default_value;
    if (const auto b = from_bike.find(p.name);
        b != from_bike.end() && b->second >= p.min_value && b->second <= p.max_value) {
      v = b->second;
    }
    if (const auto u = options.params.find(p.name); u != options.params.end()) v = u->second;
    values[p.name] = options.snap_params ? snap(v, p.min_value, p.max_value) : v;
  }
  // A user value for an unknown name is passed on so that create() reports it.
  for (const auto& [name, v] : options.params) values.emplace(name, v);
  return values;
}

namespace {

// The parameters of a CVT plugin: its defaults, the simulated plant's MG2 limit for
// mg2_max_torque_nm, then the user's; snapped as for torque plugins.
std::map<std::string, double, std::less<>> cvt_params(const pluginhost::PluginInfo& info,
                                                      const ebike::cvt::Scenario& scenario,
                                                      const CheckOptions& options) {
  std::map<std::string, double, std::less<>> values;
  for (const pluginhost::ParamInfo& p : info.params) {
    double v = p.default_value;
    const double plant_mg2 = scenario.plant.mg2.max_torque_nm;
    if (p.name == "mg2_max_torque_nm" && plant_mg2 >= p.min_value && plant_mg2 <= p.max_value)
      v = plant_mg2;
    if (const auto u = options.params.find(p.name); u != options.params.end()) v = u->second;
    values[p.name] = options.snap_params ? snap(v, p.min_value, p.max_value) : v;
  }
  for (const auto& [name, v] : options.params) values.emplace(name, v);
  return values;
}

bool cvt_in_range(double value, double limit, double tolerance) {
  return std::isfinite(value) && std::abs(value) <= limit + tolerance;
}

ScenarioResult check_cvt_ride(pluginhost::PluginHost& host, const pluginhost::PluginInfo& info,
                              ebike::cvt::Scenario sc, const CheckOptions& options) {
  namespace ec = ebike::cvt;
  namespace fc = ebike::fixed::cvt;
  ScenarioResult r;
  r.cvt = true;
  r.scenario = sc.name;
  sc.duration_s = std::min(sc.duration_s, options.cvt_duration_s);
  const auto ticks = static_cast<std::size_t>(std::llround(sc.duration_s / sc.dt_s));
  const CvtTolerance bound = cvt_tolerance(ticks);
  r.cvt_tolerance.mg1_rad_s = options.cvt_tolerance_mg1_rad_s.value_or(bound.mg1_rad_s);
  r.cvt_tolerance.mg2_nm = options.cvt_tolerance_mg2_nm.value_or(bound.mg2_nm);
  const std::uint8_t level = options.assist_level != 0 ? options.assist_level : kAutoAssistLevel;

  const auto values = cvt_params(info, sc, options);
  auto float_instance = host.create(info.name, Numeric::kFloat, values);
  auto fixed_instance = host.create(info.name, Numeric::kFixed, values);
  if (auto* e = std::get_if<pluginhost::HostError>(&float_instance)) r.error = e->message;
  if (auto* e = std::get_if<pluginhost::HostError>(&fixed_instance)) r.error = e->message;
  if (!r.error.empty()) return r;
  pluginhost::StrategyInstance& flt_plugin = *std::get<0>(float_instance);
  pluginhost::StrategyInstance& fix_plugin = *std::get<0>(fixed_instance);

  ec::Simulator sim(sc);
  ec::EkfConfig ekf_config{};
  ekf_config.drivetrain = sc.drivetrain;
  ec::Ekf ekf(ekf_config);
  const double mg1_limit = sc.plant.mg1.max_speed_rad_s;
  const double mg2_limit = sc.plant.mg2.max_torque_nm;
  const fc::Duration dt_q = ebike::fixed::from_double<fc::Duration>(sc.dt_s);

  // One tick's inputs: the Estimate quantised once; the float plugin gets the exact doubles of
  // the Q words. The brake flag is the rider's brake of the last tick.
  pluginhost::CvtInputFloat in_f{};
  pluginhost::CvtInputFixed in_q{};
  const auto prepare = [&](const ec::Estimate& e, bool brake) {
    in_q.estimate = ebike::fixed::host::to_fixed(e);
    in_q.dt_s = dt_q;
    in_q.assist_level = level;
    in_q.brake = brake;
    in_f.estimate = ebike::fixed::host::to_double(in_q.estimate);
    in_f.dt_s = dt_q.to_double();
    in_f.assist_level = level;
    in_f.brake = brake;
  };
  prepare(ekf.step(sim.initial_measurement()), sim.truth().brake_force_n > 0.0);
  if (flt_plugin.reset_cvt(pluginhost::CvtSeedFloat{{}, in_f}) != StepStatus::kOk) ++r.faults;
  if (fix_plugin.reset_cvt(pluginhost::CvtSeedFixed{{}, in_q}) != StepStatus::kOk) ++r.faults;

  for (std::size_t i = 0; i < ticks; ++i) {
    ec::Command a{};
    fc::Command b_q{};
    if (flt_plugin.step_cvt(in_f, a) != StepStatus::kOk) ++r.faults;
    if (fix_plugin.step_cvt(in_q, b_q) != StepStatus::kOk) ++r.faults;
    const ec::Command b = ebike::fixed::host::to_double(b_q);
    track(r.max_mg1_error_rad_s, &r.worst_mg1_tick, i, a.mg1_speed_target_rad_s,
          b.mg1_speed_target_rad_s);
    track(r.max_mg2_error_nm, &r.worst_mg2_tick, i, a.mg2_torque_target_nm, b.mg2_torque_target_nm);
    for (const ec::Command& c : {a, b}) {
      if (!cvt_in_range(c.mg1_speed_target_rad_s, mg1_limit, r.cvt_tolerance.mg1_rad_s) ||
          !cvt_in_range(c.mg2_torque_target_nm, mg2_limit, r.cvt_tolerance.mg2_nm)) {
        ++r.out_of_range;
      }
    }
    const ec::SimStep st = sim.step(a);
    prepare(ekf.step(st.measurement), st.truth.brake_force_n > 0.0);
  }
  r.samples = ticks;
  return r;
}

CheckReport check_cvt_plugin(pluginhost::PluginHost& host, const pluginhost::PluginInfo& info,
                             const CheckOptions& options, CheckReport report) {
  namespace presets = ebike::cvt::scenarios;
  if (!(options.cvt_duration_s > 0.0)) {
    report.errors.push_back("CVT ride duration must be positive");
    return report;
  }
  for (const ebike::cvt::Scenario& sc :
       {presets::start_from_standstill(), presets::stop_pedalling_at_speed(),
        presets::standstill_foot_on_pedal(), presets::backpedal_at_speed(),
        presets::uphill_constant()}) {
    report.scenarios.push_back(check_cvt_ride(host, info, sc, options));
  }
  return report;
}

}  // namespace

namespace {

// Why a plugin named like a law of the cores may not get its derived bound before any ride:
// the bounds assume the equivalence suite's set-up (harness/law_tolerance.hpp). Empty = none.
std::string setup_mismatch(const CheckOptions& options) {
  if (!options.params.empty()) return "--param was given";
  if (options.assist_level != 0) return "--assist-level was given";
  if (!options.snap_params) return "--no-snap was given";
  return {};
}

std::string fmt_nm(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

CheckReport check_plugin(pluginhost::PluginHost& host, std::string_view name,
                         const CheckOptions& options) {
  CheckReport report;
  const std::string law_name(name);
  const TorqueTolerance candidate = default_tolerance(name);
  // The derived bound is granted only if every condition below holds; until then it is a
  // candidate whose rides are also checked against the core law (identity).
  std::string refusal = candidate.derived ? setup_mismatch(options) : std::string{};
  const bool user = options.tolerance_nm.has_value();
  const bool try_identity = !user && candidate.derived && refusal.empty();
  const pluginhost::PluginInfo* info = host.find(name);
  if (info == nullptr) {
    report.errors.push_back("no plugin named '" + law_name + "' is loaded");
    return report;
  }
  report.drivetrain = info->drivetrain;
  if (!info->provides_float || !info->provides_fixed) {
    report.errors.push_back("plugin '" + info->name + "' provides only " +
                            (info->provides_float ? "float" : "fixed") +
                            " numerics: the checker compares float and fixed and needs both");
    return report;
  }
  if (info->drivetrain == pluginhost::Drivetrain::kCvt)
    return check_cvt_plugin(host, *info, options, std::move(report));
  const std::vector<fs::path> files = scenario_files(options.scenario_dir);
  if (files.empty())
    report.errors.push_back("no *.toml scenario in '" + options.scenario_dir.string() + "'");

  // The float output has no quantisation error: its range slack is always the generic value.
  // The fixed output's slack is the tolerance that applies to the law output, known only after
  // the rides: count it at both candidates.
  const double fixed_slack_if_granted = user ? *options.tolerance_nm : candidate.law_nm;
  std::vector<std::size_t> fixed_oor_generic;
  std::vector<std::size_t> fixed_oor_granted;
  bool identical = try_identity;
  std::string identity_failure;

  for (const fs::path& file : files) {
    ScenarioResult r;
    r.scenario = file.stem().string();
    std::size_t oor_generic = 0;
    std::size_t oor_granted = 0;
    const auto finish = [&](ScenarioResult&& result) {
      fixed_oor_generic.push_back(oor_generic);
      fixed_oor_granted.push_back(oor_granted);
      report.scenarios.push_back(std::move(result));
    };
    const scenario::LoadResult loaded = scenario::load_scenario_file(file);
    if (!loaded.ok()) {
      r.error = loaded.error().to_string();
      finish(std::move(r));
      continue;
    }
    sim::Scenario sc = loaded.scenario();
    if (options.assist_level != 0) {
      sc.events.assist_level = {sim::AssistChange{0.0, options.assist_level}};
    } else if (sc.events.assist_level.empty()) {
      sc.events.assist_level = {sim::AssistChange{0.0, kAutoAssistLevel}};
    }
    if (candidate.derived && refusal.empty() && sc.duration_s > harness::kLawToleranceMaxRideS) {
      refusal = "ride '" + r.scenario + "' lasts " + fmt_nm(sc.duration_s) + " s, beyond the " +
                fmt_nm(harness::kLawToleranceMaxRideS) + " s the bound is derived for";
    }
    const harness::ChainConfig config = harness::configure_for(sc, harness::default_chain_config());
    r.rated_torque_nm = config.limiter_params.max_torque_nm;
    const auto values = plugin_params(*info, sc, options);
    auto float_instance = host.create(name, Numeric::kFloat, values);
    auto fixed_instance = host.create(name, Numeric::kFixed, values);
    if (auto* e = std::get_if<pluginhost::HostError>(&float_instance)) r.error = e->message;
    if (auto* e = std::get_if<pluginhost::HostError>(&fixed_instance)) r.error = e->message;
    if (!r.error.empty()) {
      identical = false;
      finish(std::move(r));
      continue;
    }
    // The core law with the plugin's parameter values, in both numerics, on the same inputs:
    // a plugin that is that law reproduces both outputs exactly (its float instance runs the
    // float law on the same doubles, its fixed instance the fixed law on the same Q words).
    std::unique_ptr<harness::Chain> core_float;
    std::unique_ptr<harness::Chain> core_fixed;
    if (identical) {
      if (const auto p = catalog_params(values)) {
        harness::ChainConfig core = config;
        core.law_params = *p;
        core_float = harness::make_chain(name, harness::NumericKind::Float, core);
        core_fixed = harness::make_chain(name, harness::NumericKind::Fixed, core);
      }
      if (!core_float || !core_fixed) {
        identical = false;
        identity_failure = "it is not that law (its parameters are not the built-in law's)";
      }
    }
    // The float limiter holds the fixed limiter's values (as harness::compare_float_fixed).
    PluginChain float_chain(std::move(std::get<0>(float_instance)),
                            harness::quantised(config).limiter_params);
    PluginChain fixed_chain(std::move(std::get<0>(fixed_instance)), config.limiter_params);
    const harness::RunResult reference = harness::run_closed_loop(sc, float_chain);
    for (std::size_t i = 0; i < reference.ticks.size(); ++i) {
      const harness::TickRecord& tick = reference.ticks[i];
      const harness::ChainOutput out = fixed_chain.step(tick.input);
      track(r.max_law_error_nm, nullptr, i, tick.output.law_torque_nm, out.law_torque_nm);
      track(r.max_motor_error_nm, &r.worst_tick, i, tick.output.motor_torque_nm,
            out.motor_torque_nm);
      if (out.state != tick.output.state) ++r.state_mismatches;
      if (!in_range(tick.output.law_torque_nm, r.rated_torque_nm, kGenericToleranceNm))
        ++r.out_of_range;
      if (!in_range(out.law_torque_nm, r.rated_torque_nm, kGenericToleranceNm)) ++oor_generic;
      if (!in_range(out.law_torque_nm, r.rated_torque_nm, fixed_slack_if_granted)) ++oor_granted;
      if (identical &&
          (!same_bits(core_float->step(tick.input).law_torque_nm, tick.output.law_torque_nm) ||
           !same_bits(core_fixed->step(tick.input).law_torque_nm, out.law_torque_nm))) {
        identical = false;
        identity_failure = "its outputs differ from it (ride '" + r.scenario + "', tick " +
                           std::to_string(i) + ")";
      }
    }
    r.samples = reference.ticks.size();
    r.faults = float_chain.faults() + fixed_chain.faults();
    finish(std::move(r));
  }

  const std::string generic = "generic tolerance " + fmt_nm(kGenericToleranceNm) + " N·m";
  const std::string like = "named like the built-in law '" + law_name + "'";
  if (user) {
    report.tolerance = TorqueTolerance{*options.tolerance_nm, *options.tolerance_nm, false, {}};
    report.tolerance.reason = "given with --tolerance-nm";
  } else if (!candidate.derived) {
    report.tolerance = TorqueTolerance{};
    report.tolerance.reason = generic + ": not a law of the cores";
  } else if (!refusal.empty()) {
    report.tolerance = TorqueTolerance{};
    report.tolerance.reason = like +
                              ", but its derived bound assumes the equivalence suite's "
                              "set-up (default parameters, each scenario's assist schedule, "
                              "rides <= " +
                              fmt_nm(harness::kLawToleranceMaxRideS) + " s) and " + refusal + ": " +
                              generic;
  } else if (!identical || report.scenarios.empty()) {
    report.tolerance = TorqueTolerance{};
    report.tolerance.reason =
        like + " but " +
        (identity_failure.empty() ? std::string("it was not checked") : identity_failure) + ": " +
        generic;
  } else {
    report.tolerance = candidate;
    report.tolerance.reason = "derived for the built-in law '" + law_name +
                              "': its float and fixed outputs equal the cores' bit for bit on "
                              "every ride";
  }
  const bool granted_slack = user || report.tolerance.derived;
  for (std::size_t k = 0; k < report.scenarios.size(); ++k) {
    report.scenarios[k].out_of_range += granted_slack ? fixed_oor_granted[k] : fixed_oor_generic[k];
  }
  return report;
}

}  // namespace ebike::plugincheck
