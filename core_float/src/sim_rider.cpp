#include "ebike/sim/rider.hpp"

#include <algorithm>
#include <cmath>

namespace ebike::sim {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
}  // namespace

Rider::Rider(const RiderParams& params) noexcept
    : params_(params), crank_rad_(wrap_angle_rad(params.initial_crank_angle_rad)) {
  turns_ = static_cast<std::int64_t>(std::floor(params.initial_crank_angle_rad / kTwoPi));
}

// crank_angle_unwrapped_rad(), update() and advance() are inline in rider.hpp (per-tick path).

}  // namespace ebike::sim
