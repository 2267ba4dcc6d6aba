#include "ebike/plugincheck/check.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <system_error>
#include <utility>
#include <variant>

#include "ebike/fixed/host/law_convert.hpp"
#include "ebike/fixed/host/limiter_convert.hpp"
#include "ebike/fixed/safety_limiter.hpp"
#include "ebike/float/safety_limiter.hpp"
#include "ebike/harness/run.hpp"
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

bool CheckReport::passed() const noexcept {
  if (!errors.empty() || scenarios.empty()) return false;
  return std::all_of(scenarios.begin(), scenarios.end(),
                     [&](const ScenarioResult& s) { return s.passed(tolerance_nm); });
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

CheckReport check_plugin(pluginhost::PluginHost& host, std::string_view name,
                         const CheckOptions& options) {
  CheckReport report;
  report.tolerance_nm = options.tolerance_nm;
  const pluginhost::PluginInfo* info = host.find(name);
  if (info == nullptr) {
    report.errors.push_back("no plugin named '" + std::string(name) + "' is loaded");
    return report;
  }
  if (!info->provides_float || !info->provides_fixed) {
    report.errors.push_back("plugin '" + info->name + "' provides only " +
                            (info->provides_float ? "float" : "fixed") +
                            " numerics: the checker compares float and fixed and needs both");
    return report;
  }
  const std::vector<fs::path> files = scenario_files(options.scenario_dir);
  if (files.empty())
    report.errors.push_back("no *.toml scenario in '" + options.scenario_dir.string() + "'");

  for (const fs::path& file : files) {
    ScenarioResult r;
    r.scenario = file.stem().string();
    const scenario::LoadResult loaded = scenario::load_scenario_file(file);
    if (!loaded.ok()) {
      r.error = loaded.error().to_string();
      report.scenarios.push_back(std::move(r));
      continue;
    }
    sim::Scenario sc = loaded.scenario();
    if (options.assist_level != 0) {
      sc.events.assist_level = {sim::AssistChange{0.0, options.assist_level}};
    } else if (sc.events.assist_level.empty()) {
      sc.events.assist_level = {sim::AssistChange{0.0, kAutoAssistLevel}};
    }
    const harness::ChainConfig config = harness::configure_for(sc, harness::default_chain_config());
    r.rated_torque_nm = config.limiter_params.max_torque_nm;
    const auto values = plugin_params(*info, sc, options);
    auto float_instance = host.create(name, Numeric::kFloat, values);
    auto fixed_instance = host.create(name, Numeric::kFixed, values);
    if (auto* e = std::get_if<pluginhost::HostError>(&float_instance)) r.error = e->message;
    if (auto* e = std::get_if<pluginhost::HostError>(&fixed_instance)) r.error = e->message;
    if (!r.error.empty()) {
      report.scenarios.push_back(std::move(r));
      continue;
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
      if (!in_range(tick.output.law_torque_nm, r.rated_torque_nm, options.tolerance_nm))
        ++r.out_of_range;
      if (!in_range(out.law_torque_nm, r.rated_torque_nm, options.tolerance_nm)) ++r.out_of_range;
    }
    r.samples = reference.ticks.size();
    r.faults = float_chain.faults() + fixed_chain.faults();
    report.scenarios.push_back(std::move(r));
  }
  return report;
}

}  // namespace ebike::plugincheck
