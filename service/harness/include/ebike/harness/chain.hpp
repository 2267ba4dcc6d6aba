// A control chain — one assist law followed by the safety limiter — in either numeric,
// behind one host-side interface, so that the simulator program, the equivalence harness and
// the tests can run any law by name in float or in fixed point.
//
// Conventions
// - Host-side only (heap and virtual dispatch are fine here; the control path of the daemon
//   uses the cores directly).
// - Inputs and outputs are float numerics (SI doubles); the fixed chain converts its input to
//   Q formats with fixed::host::to_fixed and its outputs back with to_double, so what it
//   computes in between is exactly what the production core computes.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "ebike/float/numerics.hpp"
#include "ebike/law/interface.hpp"
#include "ebike/law/params.hpp"
#include "ebike/law/safety.hpp"

namespace ebike::harness {

enum class NumericKind { Float, Fixed };

[[nodiscard]] std::string_view to_string(NumericKind kind) noexcept;

struct ChainConfig {
  law::AssistParams<flt::Numerics> law_params;
  law::LimiterParams<flt::Numerics> limiter_params;
  // Off only to reproduce the papers' open-loop studies (Ho et al. sec. 4 has no speed limit,
  // no power cap, no slew): the law's command then goes straight to the simulated motor.
  // assistd has no such switch.
  bool apply_limiter = true;
};

// The defaults of both cores.
[[nodiscard]] ChainConfig default_chain_config();

// The parameters exactly as the fixed core holds them, back in doubles: a float chain built
// from this computes with the fixed chain's parameters, so the two differ only by arithmetic.
[[nodiscard]] ChainConfig quantised(const ChainConfig& config);

struct ChainOutput {
  double law_torque_nm = 0.0;    // what the law asked for
  double motor_torque_nm = 0.0;  // what the limiter let through
  law::SafetyFault faults = law::SafetyFault::kNone;
  law::LimiterState state = law::LimiterState::kCutoff;
};

class Chain {
 public:
  virtual ~Chain() = default;
  Chain() = default;
  Chain(const Chain&) = delete;
  Chain& operator=(const Chain&) = delete;

  virtual ChainOutput step(const law::AssistInput<flt::Numerics>& in) = 0;
  // The rider's explicit reset (power cycle, long button press): clears a latched hazardous
  // fault in the limiter (SafetyLimiter::rider_reset(); never kBadConfig). Assist then
  // restarts from zero, only with pedalling, at the slew rate.
  virtual void rider_reset() = 0;
  [[nodiscard]] virtual std::string_view law_name() const = 0;
  [[nodiscard]] virtual NumericKind numeric() const = 0;
};

// Names of every law, in the cores' registry order.
[[nodiscard]] std::vector<std::string_view> law_names();

// nullptr when no law has that name.
[[nodiscard]] std::unique_ptr<Chain> make_chain(std::string_view law, NumericKind numeric,
                                                const ChainConfig& config);

}  // namespace ebike::harness
