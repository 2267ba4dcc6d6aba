#include "ebike/assistd/daemon.hpp"

#include <cstdio>
#include <sstream>
#include <thread>

#include "ebike/assistd/cvt_safe_strategy.hpp"
#include "ebike/assistd/notify.hpp"
#include "ebike/assistd/plugin_strategy.hpp"

namespace ebike::assistd {

namespace {

using namespace std::chrono_literals;
using Json = nlohmann::json;

constexpr std::size_t kSwapHistory = 64;
constexpr auto kSwapTimeout = 2s;  // the loop takes a strategy within a period or two
constexpr auto kResetTimeout = 1s;

std::string_view limiter_state_name(std::uint8_t state) {
  switch (static_cast<law::LimiterState>(state)) {
    case law::LimiterState::kLatched:
      return "latched";
    case law::LimiterState::kBraking:
      return "braking";
    case law::LimiterState::kWalk:
      return "walk";
    case law::LimiterState::kAssist:
      return "assist";
    case law::LimiterState::kCutoff:
      return "cutoff";
  }
  return "unknown";
}

Json latency_json(const LatencyHistogram::Summary& s) {
  return Json{{"count", s.count},
              {"p50_us", static_cast<double>(s.p50_ns) * 1e-3},
              {"p99_us", static_cast<double>(s.p99_ns) * 1e-3},
              {"max_us", static_cast<double>(s.max_ns) * 1e-3},
              {"mean_us", s.mean_ns * 1e-3}};
}

// Names of the input-conditioning stage's law::FaultCode bits (docs/faults.md).
std::vector<std::string> conditioning_fault_names(std::uint32_t bits) {
  std::vector<std::string> names;
  for (const law::FaultSpec& f : law::kFaultTable) {
    if ((bits & law::fault_bit(f.code)) != 0u) names.emplace_back(f.name);
  }
  return names;
}

// Occurrences per law::FaultCode by name, every code present (a stable schema for tools).
Json conditioning_fault_counts_json(const std::array<std::uint16_t, law::kFaultCount>& counts) {
  Json j = Json::object();
  for (const law::FaultSpec& f : law::kFaultTable)
    j[std::string(f.name)] = counts[static_cast<std::size_t>(f.code)];
  return j;
}

// Names of the set bits of a word, from a table of (bit, name).
template <std::size_t N>
std::vector<std::string> bit_names(std::uint32_t bits,
                                   const std::pair<std::uint32_t, const char*> (&table)[N]) {
  std::vector<std::string> names;
  for (const auto& [bit, name] : table)
    if ((bits & bit) != 0u) names.emplace_back(name);
  return names;
}

// cvt::CvtLimiterFault (ebike/cvt/limiter.hpp).
std::vector<std::string> cvt_limiter_fault_names(std::uint32_t bits) {
  static constexpr std::pair<std::uint32_t, const char*> kNames[] = {
      {cvt::kCvtLimEstimateInvalid, "estimate_invalid"},
      {cvt::kCvtLimAssistOff, "assist_off"},
      {cvt::kCvtLimBrake, "brake"},
      {cvt::kCvtLimSpeedFade, "speed_fade"},
      {cvt::kCvtLimOverSpeed, "over_speed"},
      {cvt::kCvtLimPowerLimited, "power_limited"},
      {cvt::kCvtLimMg2Slew, "mg2_slew"},
      {cvt::kCvtLimMg1Clamped, "mg1_clamped"},
      {cvt::kCvtLimMg1Slew, "mg1_slew"},
      {cvt::kCvtLimForcedSafe, "forced_safe"},
      {cvt::kCvtLimMg1TorqueCap, "mg1_torque_cap"},
      {cvt::kCvtLimBadMg1Command, "bad_mg1_command"},
      {cvt::kCvtLimBadMg2Command, "bad_mg2_command"},
      {cvt::kCvtLimBadConfig, "bad_config"},
  };
  return bit_names(bits, kNames);
}

// cvt::ekf_fault (ebike/cvt/ekf.hpp; the fixed filter uses the same values).
std::vector<std::string> estimator_fault_names(std::uint32_t bits) {
  static constexpr std::pair<std::uint32_t, const char*> kNames[] = {
      {cvt::ekf_fault::kNonFiniteMeasurement, "non_finite_measurement"},
      {cvt::ekf_fault::kGated, "gated"},
      {cvt::ekf_fault::kResync, "resync"},
      {cvt::ekf_fault::kVarianceClamped, "variance_clamped"},
      {cvt::ekf_fault::kStateClamped, "state_clamped"},
      {cvt::ekf_fault::kBadDt, "bad_dt"},
      {cvt::ekf_fault::kFilterReset, "filter_reset"},
  };
  return bit_names(bits, kNames);
}

std::string_view estimator_mode_name(std::uint8_t mode) {
  switch (static_cast<cvt::EstimatorMode>(mode)) {
    case cvt::EstimatorMode::kStandstill:
      return "standstill";
    case cvt::EstimatorMode::kConstantTorque:
      return "constant_torque";
    case cvt::EstimatorMode::kSine:
      return "sine";
  }
  return "unknown";
}

// The refusal of a strategy of the other drivetrain (start-up, switch, set_param).
std::string drivetrain_mismatch(std::string_view strategy, Drivetrain strategy_drivetrain,
                                std::string_view backend, Drivetrain backend_drivetrain) {
  return "strategy " + std::string(strategy) + " drives the " +
         std::string(to_string(strategy_drivetrain)) + " drivetrain, but the " +
         std::string(backend) + " backend is a " + std::string(to_string(backend_drivetrain)) +
         " drivetrain: refused";
}

Json params_json(const ParamValues& params) {
  Json j = Json::object();
  for (const auto& [name, value] : params) j[name] = value;
  return j;
}

}  // namespace

std::vector<std::string> fault_names(std::uint32_t bits) {
  static constexpr std::pair<std::uint32_t, const char*> kNames[] = {
      {1u << 0, "brake"},
      {1u << 1, "not_pedalling"},
      {1u << 2, "cutoff_distance"},
      {1u << 3, "assist_off"},
      {1u << 4, "speed_fade"},
      {1u << 5, "over_speed"},
      {1u << 6, "walk"},
      {1u << 7, "torque_limited"},
      {1u << 8, "power_limited"},
      {1u << 9, "slew_limited"},
      {1u << 16, "bad_pedal_torque"},
      {1u << 17, "bad_crank_angle"},
      {1u << 18, "bad_cadence"},
      {1u << 19, "bad_wheel_speed"},
      {1u << 20, "bad_dt"},
      {1u << 21, "bad_assist_level"},
      {1u << 22, "bad_estimate"},
      {1u << 23, "bad_command"},
      {1u << 24, "bad_config"},
      {to_bits(DaemonFault::kOverrun), "overrun"},
      {to_bits(DaemonFault::kBackendInvalid), "backend_invalid"},
      {to_bits(DaemonFault::kFallbackActive), "fallback_active"},
      {to_bits(DaemonFault::kStrategyFault), "strategy_fault"},
      {to_bits(DaemonFault::kDeadlineFault), "deadline_fault"},
  };
  std::vector<std::string> names;
  for (const auto& [bit, name] : kNames)
    if ((bits & bit) != 0u) names.emplace_back(name);
  return names;
}

Daemon::Daemon(DaemonConfig config) : config_(std::move(config)) {}

Daemon::~Daemon() {
  if (loop_) loop_->stop();
  if (hub_) hub_->stop();
}

std::string Daemon::start() {
  if (started_) return "already started";
  if (std::string error = validate(config_); !error.empty()) return error;
  host_ = std::make_unique<pluginhost::PluginHost>(config_.plugin_dir);
  for (const auto& error : host_->load_all())
    std::fprintf(stderr, "assistd: plugin refused: %s\n", error.message.c_str());

  // The backend first: its drivetrain decides which strategies may run.
  BackendConfig backend_config = config_.backend;
  backend_config.period_us = config_.loop.period_us;
  BackendMade backend = make_backend(backend_config);
  if (!backend.backend) return backend.error;
  backend_ = std::move(backend.backend);
  const Drivetrain drivetrain = backend_->drivetrain();

  auto made =
      make_plugin_strategy(*host_, config_.strategy, config_.loop.numeric, config_.strategy_params);
  if (auto* error = std::get_if<std::string>(&made))
    return "strategy.name: " + config_.strategy + ": " + *error;
  if (const Drivetrain d = std::get<0>(made)->drivetrain(); d != drivetrain)
    return "strategy.name: " +
           drivetrain_mismatch(config_.strategy, d, backend_->name(), drivetrain);
  // The fallback exists from the start so that switching to it needs nothing from the heap.
  // CVT: the built-in safe strategy (cvt_safe_strategy.hpp); strategy.fallback names the
  // torque drivetrain's.
  std::variant<std::unique_ptr<Strategy>, std::string> fallback;
  if (drivetrain == Drivetrain::kCvt) {
    fallback = std::unique_ptr<Strategy>(std::make_unique<CvtSafeStrategy>(config_.loop.numeric));
  } else {
    fallback = make_plugin_strategy(*host_, config_.fallback, config_.loop.numeric, {});
    if (auto* error = std::get_if<std::string>(&fallback))
      return "strategy.fallback: " + config_.fallback + ": " + *error;
    if (const Drivetrain d = std::get<0>(fallback)->drivetrain(); d != drivetrain)
      return "strategy.fallback: " +
             drivetrain_mismatch(config_.fallback, d, backend_->name(), drivetrain);
  }

  LoopConfig loop_config = config_.loop;
  if (std::string error =
          resolve_conditioning(config_, backend_->torque_sensor(), loop_config.conditioning);
      !error.empty())
    return error;

  try {
    loop_ = std::make_unique<ControlLoop>(loop_config, *backend_, std::move(std::get<0>(made)),
                                          std::move(std::get<0>(fallback)));
    hub_ = std::make_unique<TelemetryHub>(loop_->telemetry(), config_.telemetry_csv);
  } catch (const std::exception& e) {
    return e.what();
  }
  hub_->start();
  loop_->start();
  for (const auto& warning : loop_->status().warnings)
    std::fprintf(stderr, "assistd: warning: %s\n", warning.c_str());
  started_at_ = std::chrono::steady_clock::now();
  started_ = true;
  return {};
}

void Daemon::drain_swap_events() {
  for (const SwapEvent& e : loop_->take_swap_events()) {
    if (e.reason == SwapReason::kRequest) ++requested_swaps_seen_;
    swap_history_.push_back(e);
    if (swap_history_.size() > kSwapHistory) swap_history_.pop_front();
  }
}

void Daemon::service() {
  std::lock_guard lock(state_mutex_);
  loop_->collect_retired();
  drain_swap_events();
}

std::string Daemon::status_line() {
  const LoopStatus s = loop_->status();
  const Strategy* active = nullptr;
  std::ostringstream o;
  {
    std::lock_guard lock(state_mutex_);
    active = loop_->active_strategy();
    o << "cycle " << s.cycles << ", " << active->name() << " (" << to_string(s.numeric) << ")";
  }
  if (s.drivetrain == Drivetrain::kCvt) {
    o << ", cvt: est " << s.cvt.cyclist_torque_nm << " N·m " << s.cvt.bike_speed_mps << " m/s "
      << estimator_mode_name(s.cvt.estimator_mode) << (s.cvt.safe_mode ? ", SAFE MODE" : "");
  }
  o << ", overruns " << s.overruns << ", wake p99 "
    << static_cast<double>(s.wake_latency.p99_ns) * 1e-3 << " us";
  if (s.deadline_fault) o << ", DEADLINE FAULT";
  if (s.fallback_active) o << ", fallback active";
  if (s.limiter_latched) o << ", limiter latched";
  if (s.conditioning_fault_bits != 0u) {
    o << ", conditioning faults";
    for (const auto& name : conditioning_fault_names(s.conditioning_fault_bits)) o << ' ' << name;
  }
  return o.str();
}

int Daemon::run() {
  if (!started_) return 1;
  notify::ready(status_line());
  const auto watchdog = notify::watchdog_interval();
  auto last_check = std::chrono::steady_clock::now();
  auto last_status = last_check;
  std::uint64_t cycles_at_check = loop_->cycles();
  while (!stop_requested()) {
    std::this_thread::sleep_for(10ms);
    service();
    const auto now = std::chrono::steady_clock::now();
    // WATCHDOG=1 only while the loop is alive: a stuck loop lets systemd restart us. Alive
    // means at least half the cycles the period promises since the last check, so a loop
    // crawling at one cycle a second does not keep the watchdog fed either.
    if (watchdog.count() > 0 && now - last_check >= watchdog / 2) {
      const std::uint64_t cycles = loop_->cycles();
      const double expected_cycles = std::chrono::duration<double>(now - last_check).count() /
                                     (static_cast<double>(config_.loop.period_us) * 1e-6);
      if (cycles > cycles_at_check &&
          static_cast<double>(cycles - cycles_at_check) >= 0.5 * expected_cycles) {
        notify::watchdog();
      }
      cycles_at_check = cycles;
      last_check = now;
    }
    if (now - last_status >= 5s) {
      notify::status(status_line());
      last_status = now;
    }
    if (config_.duration_s > 0.0 &&
        now - started_at_ >= std::chrono::duration<double>(config_.duration_s)) {
      break;
    }
  }
  notify::stopping();
  loop_->stop();
  hub_->stop();
  service();
  std::fprintf(stderr, "assistd: stopped: %s\n", status_line().c_str());
  return 0;
}

ControlReply Daemon::status() {
  const LoopStatus s = loop_->status();
  Json j;
  j["running"] = s.running;
  j["uptime_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_at_).count();
  j["cycles"] = s.cycles;
  j["period_us"] = s.period_us;
  j["numeric"] = std::string(to_string(s.numeric));
  j["drivetrain"] = std::string(to_string(s.drivetrain));
  j["assist_level"] = s.assist_level;
  j["motor_torque_nm"] = s.motor_torque_nm;
  j["deadline"] = Json{{"overruns", s.overruns},
                       {"skipped_deadlines", s.skipped_deadlines},
                       {"consecutive_overruns", s.consecutive_overruns},
                       {"max_work_us", static_cast<double>(s.max_work_ns) * 1e-3},
                       {"overrun_limit", config_.loop.overrun_limit},
                       {"wake_latency", latency_json(s.wake_latency)}};
  {
    std::lock_guard lock(state_mutex_);
    drain_swap_events();
    const Strategy* active = loop_->active_strategy();
    Json swaps = Json::array();
    for (const SwapEvent& e : swap_history_) {
      swaps.push_back(Json{{"cycle", e.cycle},
                           {"generation", e.generation},
                           {"reason", e.reason == SwapReason::kFallback ? "fallback" : "request"},
                           {"cost_ns", e.cost_ns}});
    }
    j["strategy"] = Json{{"name", std::string(active->name())},
                         {"numeric", std::string(to_string(active->numeric()))},
                         {"drivetrain", std::string(to_string(active->drivetrain()))},
                         {"params", params_json(active->params())},
                         {"generation", s.generation},
                         {"fallback", std::string(loop_->fallback_strategy().name())},
                         {"fallback_active", s.fallback_active}};
    j["swaps"] = Json{{"count", s.swaps},
                      {"last_cycle", s.last_swap_cycle},
                      {"last_cost_ns", s.last_swap_cost_ns},
                      {"max_cost_ns", s.max_swap_cost_ns},
                      {"recent", swaps}};
  }
  j["faults"] = Json{{"daemon_bits", s.daemon_fault_bits},
                     {"daemon", fault_names(s.daemon_fault_bits)},
                     {"deadline_fault", s.deadline_fault},
                     {"deadline_fault_cycle", s.deadline_fault_cycle},
                     {"strategy_faults", s.strategy_faults},
                     {"last_strategy_fault_cycle", s.last_strategy_fault_cycle},
                     {"resets", s.fault_resets}};
  if (s.drivetrain == Drivetrain::kCvt) {
    const CvtLoopStatus& c = s.cvt;
    j["limiter"] = Json{{"kind", "cvt"},
                        {"state", c.safe_mode ? "safe" : "normal"},
                        {"latched", s.limiter_latched},
                        {"fault_bits", s.limiter_fault_bits},
                        {"faults", cvt_limiter_fault_names(s.limiter_fault_bits)},
                        {"freewheel_mg1_rad_s", c.freewheel_mg1_rad_s}};
    j["estimator"] = Json{{"enabled", true},
                          {"kind", "ekf10"},
                          {"numeric", std::string(to_string(s.numeric))},
                          {"scheme", std::string(to_string(c.scheme))},
                          {"mode", std::string(estimator_mode_name(c.estimator_mode))},
                          {"valid", c.estimate_valid},
                          {"fault_bits", c.estimator_fault_bits},
                          {"faults", estimator_fault_names(c.estimator_fault_bits)},
                          {"latched_fault_bits", c.estimator_latched_faults},
                          {"latched_faults", estimator_fault_names(c.estimator_latched_faults)},
                          {"cyclist_torque_nm", c.cyclist_torque_nm},
                          {"crank_speed_rad_s", c.crank_speed_rad_s},
                          {"bike_speed_mps", c.bike_speed_mps},
                          {"gradient_rad", c.gradient_rad},
                          {"mg1_speed_rad_s", c.mg1_speed_rad_s}};
    j["cvt"] = Json{{"mg1_speed_target_rad_s", c.mg1_speed_target_rad_s},
                    {"mg1_speed_requested_rad_s", c.mg1_speed_requested_rad_s},
                    {"mg2_torque_nm", c.mg2_torque_nm},
                    {"mg2_torque_requested_nm", c.mg2_torque_requested_nm},
                    {"safe_mode", c.safe_mode},
                    {"mg1_torque_cap_nm", c.mg1_torque_cap_nm},
                    {"mg1_torque_cap_state", mg1_cap_state_name(c.mg1_torque_cap_state)}};
  } else {
    j["limiter"] = Json{{"state", std::string(limiter_state_name(s.limiter_state))},
                        {"latched", s.limiter_latched},
                        {"fault_bits", s.limiter_fault_bits},
                        {"faults", fault_names(s.limiter_fault_bits)}};
    j["estimator"] = Json{{"enabled", false}};
  }
  j["conditioning"] =
      Json{{"enabled", s.conditioning_enabled},
           {"fault_bits", s.conditioning_fault_bits},
           {"faults", conditioning_fault_names(s.conditioning_fault_bits)},
           {"fault_counts", conditioning_fault_counts_json(s.conditioning_fault_counts)}};
  const BackendStatus b = backend_->status();
  j["backend"] = Json{{"name", backend_->name()},
                      {"ok", b.ok},
                      {"finished", b.finished},
                      {"errors", b.errors},
                      {"description", b.description}};
  const TelemetryHubStats t = hub_->stats();
  j["telemetry"] = Json{{"dropped", t.ring_dropped + t.subscriber_dropped},
                        {"ring_dropped", t.ring_dropped},
                        {"subscriber_dropped", t.subscriber_dropped},
                        {"subscribers", t.subscribers},
                        {"records", t.records},
                        {"csv_rows", t.csv_rows}};
  j["warnings"] = s.warnings;
  return ControlReply::success(std::move(j));
}

ControlReply Daemon::list_plugins() {
  Json list = Json::array();
  for (const pluginhost::PluginInfo& p : host_->list()) {
    Json params = Json::array();
    for (const auto& q : p.params) {
      params.push_back(Json{{"name", q.name},
                            {"description", q.description},
                            {"min", q.min_value},
                            {"max", q.max_value},
                            {"default", q.default_value}});
    }
    Json numerics = Json::array();
    if (p.provides_float) numerics.push_back("float");
    if (p.provides_fixed) numerics.push_back("fixed");
    list.push_back(
        Json{{"name", p.name},
             {"version", p.version},
             {"description", p.description},
             {"path", p.path.string()},
             {"abi", std::to_string(p.abi_major) + "." + std::to_string(p.abi_minor)},
             {"numerics", numerics},
             {"drivetrain", p.drivetrain == pluginhost::Drivetrain::kCvt ? "cvt" : "torque"},
             {"params", params}});
  }
  return ControlReply::success(std::move(list));
}

ControlReply Daemon::load_plugin(const std::string& file) {
  std::lock_guard lock(switch_mutex_);  // the host is not shared with a concurrent create()
  auto loaded = host_->load(file);
  if (auto* error = std::get_if<pluginhost::HostError>(&loaded))
    return ControlReply::failure(error->message);
  return ControlReply::success(Json{{"name", std::get<std::string>(loaded)}});
}

ControlReply Daemon::switch_strategy(const std::string& strategy,
                                     const std::map<std::string, double, std::less<>>& params) {
  std::lock_guard lock(switch_mutex_);
  return do_switch(strategy, params);
}

ControlReply Daemon::do_switch(const std::string& strategy,
                               const std::map<std::string, double, std::less<>>& params) {
  // Off the loop: this may take as long as the plugin's create() takes.
  auto made = make_plugin_strategy(*host_, strategy, config_.loop.numeric, params);
  if (auto* error = std::get_if<std::string>(&made)) return ControlReply::failure(*error);
  std::unique_ptr<Strategy> incoming = std::move(std::get<0>(made));
  // offer() would hand it back as well; refused here with the reason.
  if (incoming->drivetrain() != loop_->drivetrain())
    return ControlReply::failure(drivetrain_mismatch(strategy, incoming->drivetrain(),
                                                     backend_->name(), loop_->drivetrain()));

  const auto deadline = std::chrono::steady_clock::now() + kSwapTimeout;
  std::uint64_t seen_before = 0;
  {
    std::lock_guard lock(state_mutex_);
    drain_swap_events();
    seen_before = requested_swaps_seen_;
  }
  // Only switch_strategy/set_param offer, one at a time: the mailbox is normally empty.
  while ((incoming = loop_->offer(std::move(incoming))) != nullptr) {
    if (std::chrono::steady_clock::now() >= deadline)
      return ControlReply::failure("the control loop's mailbox stayed full");
    service();
    std::this_thread::sleep_for(100us);
  }
  // Wait for the loop's swap event (it takes the strategy once the retired slot is empty:
  // keep collecting meanwhile). The event, not the empty mailbox, says the swap is done.
  while (true) {
    service();
    {
      std::lock_guard lock(state_mutex_);
      if (requested_swaps_seen_ != seen_before) break;
    }
    if (std::chrono::steady_clock::now() >= deadline && loop_->withdraw()) {
      return ControlReply::failure("the control loop did not take the strategy (is it running?)");
    }
    std::this_thread::sleep_for(50us);
  }
  std::lock_guard lock(state_mutex_);
  Json j{{"strategy", strategy},
         {"numeric", std::string(to_string(config_.loop.numeric))},
         {"drivetrain", std::string(to_string(loop_->drivetrain()))}};
  for (auto it = swap_history_.rbegin(); it != swap_history_.rend(); ++it) {
    if (it->reason == SwapReason::kRequest) {
      j["swap_cycle"] = it->cycle;
      j["generation"] = it->generation;
      j["swap_cost_ns"] = it->cost_ns;
      break;
    }
  }
  const Strategy* active = loop_->active_strategy();
  j["params"] = params_json(active->params());
  j["active"] = std::string(active->name());
  return ControlReply::success(std::move(j));
}

ControlReply Daemon::set_param(const std::string& name, double value) {
  std::lock_guard lock(switch_mutex_);
  std::string strategy;
  std::map<std::string, double, std::less<>> params;
  {
    std::lock_guard state(state_mutex_);
    const Strategy* active = loop_->active_strategy();
    strategy = std::string(active->name());
    bool known = false;
    for (const auto& [n, v] : active->params()) {
      params[n] = v;
      known = known || n == name;
    }
    if (!known)
      return ControlReply::failure("param \"" + name + "\": strategy " + strategy +
                                   " has no such parameter");
  }
  params[name] = value;
  return do_switch(strategy, params);
}

ControlReply Daemon::set_assist_level(int level) {
  if (level < 0 || level > law::kMaxAssistLevel) {
    return ControlReply::failure("level: must be 0.." + std::to_string(law::kMaxAssistLevel) +
                                 ", got " + std::to_string(level));
  }
  loop_->set_assist_level(static_cast<std::uint8_t>(level));
  return ControlReply::success(Json{{"assist_level", level}});
}

ControlReply Daemon::reset_fault() {
  const std::uint64_t ticket = loop_->request_fault_reset();
  const auto deadline = std::chrono::steady_clock::now() + kResetTimeout;
  while (!loop_->fault_reset_done(ticket)) {
    if (std::chrono::steady_clock::now() >= deadline)
      return ControlReply::failure("the control loop did not acknowledge the reset");
    std::this_thread::sleep_for(100us);
  }
  const LoopStatus s = loop_->status();
  return ControlReply::success(Json{{"reset", true}, {"cycle", s.cycles}});
}

ControlReply Daemon::shutdown() {
  request_stop();
  return ControlReply::success(Json{{"shutdown", true}});
}

}  // namespace ebike::assistd
