// The fixed CVT EKF (ebike/fixed/cvt/ekf.hpp) computes the same bits on every target: x86-64
// with its AVX-512 kernels and speed specialisations, aarch64 (the Pi) and 32-bit ARM with the
// generic loops and the portable 128-bit limbs. This test rides the filter through every
// approximate scheme and hostile samples, hashes everything it computes (state, P~, NIS, faults,
// modes, estimates) and, when EBIKE_EKF_DIGEST_OUT names a file, writes the hashes there; ctest
// runs it natively and under qemu for each cross architecture and compares the files
// (tests/cross/cross_tests.cmake: cross_<arch>_ekf_digest). The inputs come from the float truth
// generator, so they are hashed separately: a difference there is the host's double arithmetic,
// not the filter. The exact ZOH is left out: it is only in native builds (EBIKE_FIXED_CVT_ZOH).
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>

#include "ebike/cvt/ekf.hpp"
#include "ebike/fixed/cvt/ekf.hpp"
#include "ebike/fixed/host/cvt_ekf_convert.hpp"
#include "ekf_truth.hpp"

namespace ebike::cvt {
namespace {

namespace fc = ebike::fixed::cvt;
namespace fh = ebike::fixed::host;
using namespace ekf_test_support;  // NOLINT: the float tests' truth generator (ekf_truth.hpp)

// FNV-1a over 64-bit words: any changed bit of any word changes the hash.
class Fnv {
 public:
  void add(std::uint64_t v) noexcept {
    for (int b = 0; b < 8; ++b) {
      h_ ^= (v >> (8 * b)) & 0xFFU;
      h_ *= 0x100000001B3ULL;
    }
  }
  void add_signed(std::int64_t v) noexcept { add(static_cast<std::uint64_t>(v)); }
  [[nodiscard]] std::uint64_t value() const noexcept { return h_; }

 private:
  std::uint64_t h_ = 0xCBF29CE484222325ULL;
};

struct RunDigest {
  std::uint64_t inputs = 0;
  std::uint64_t filter = 0;
};

void add_estimate(Fnv& f, const fc::Estimate& e) {
  f.add_signed(e.cyclist_torque_nm.raw());
  f.add_signed(e.cyclist_offset_nm.raw());
  f.add_signed(e.cyclist_max_nm.raw());
  f.add_signed(e.cyclist_phase_rad.raw());
  f.add(e.crank_angle.raw());
  f.add_signed(e.crank_speed_rad_s.raw());
  f.add_signed(e.wheel_speed_rad_s.raw());
  f.add_signed(e.bike_speed_mps.raw());
  f.add_signed(e.mg1_speed_rad_s.raw());
  f.add_signed(e.gradient_rad.raw());
  f.add(static_cast<std::uint64_t>(e.mode));
  f.add(e.valid ? 1U : 0U);
  f.add(e.fault_bits);
}

// The stress ride of ekf_truth.hpp (the whole-filter case of ekf_simd_test.cpp), 3000 steps:
// a light start, a hard sine, coasting, dt jitter, MG2 dropping out, re-basing, a hostile tail.
RunDigest ride_digest(fc::Ekf& f, const EkfConfig& cfg) {
  Fnv in_hash, out_hash;
  StressRide ride(cfg.drivetrain, 3000);
  for (int i = 0; i < 3000; ++i) {
    const Measurement m = ride.next();
    const fh::FixedEkfInput in = fh::to_fixed_ekf_input(m);
    in_hash.add(in.m.crank_angle.raw());
    in_hash.add(in.m.mg1_angle.raw());
    in_hash.add_signed(in.m.mg1_speed_rad_s.raw());
    in_hash.add_signed(in.m.mg1_torque_nm.raw());
    in_hash.add_signed(in.m.mg2_torque_nm.raw());
    in_hash.add(in.m.mg2_valid ? 1U : 0U);
    in_hash.add_signed(in.m.dt_s.raw());
    in_hash.add(in.invalid);
    add_estimate(out_hash, f.step(in.m, in.invalid));
    for (const fc::Wide v : f.state()) out_hash.add_signed(v);
    for (const auto& row : f.scaled_covariance())
      for (const fc::Wide v : row) out_hash.add_signed(v);
    for (const fc::Wide v : f.last_nis()) out_hash.add_signed(v);
    out_hash.add(f.latched_faults());
    out_hash.add(f.rebase_count());
  }
  return {in_hash.value(), out_hash.value()};
}

class EkfDigestTest : public ::testing::Test {};

// GIVEN explicit Euler, implicit Euler and Tustin, MG2 fitted or not, each riding 3000 steps with
// re-basing and a hostile tail WHEN a filter rides it, is reset() and rides it again THEN both
// rides hash the same (reset() leaves no cache behind), and the hashes are written to
// EBIKE_EKF_DIGEST_OUT when set (ctest compares them across targets)
TEST_F(EkfDigestTest, FixedFilterDigestIsReproducible) {
  std::string lines;
  for (const Discretisation scheme :
       {Discretisation::kExplicitEuler, Discretisation::kImplicitEuler, Discretisation::kTustin})
    for (const bool mg2 : {true, false}) {
      EkfConfig cfg;
      cfg.scheme = scheme;
      cfg.drivetrain.mg2_fitted = mg2;
      cfg.rebase_above_rad = 40.0;
      fc::Ekf f(fh::to_fixed(cfg));
      const RunDigest first = ride_digest(f, cfg);
      EXPECT_GT(f.rebase_count(), 0U);
      f.reset();
      const RunDigest second = ride_digest(f, cfg);
      EXPECT_EQ(first.inputs, second.inputs);
      EXPECT_EQ(first.filter, second.filter) << "scheme " << static_cast<int>(scheme);
      char line[96];
      std::snprintf(line, sizeof line, "scheme %d mg2 %d inputs %016llx filter %016llx\n",
                    static_cast<int>(scheme), mg2 ? 1 : 0,
                    static_cast<unsigned long long>(first.inputs),   // NOLINT(google-runtime-int)
                    static_cast<unsigned long long>(first.filter));  // NOLINT(google-runtime-int)
      lines += line;
    }
  if (const char* out = std::getenv("EBIKE_EKF_DIGEST_OUT"); out != nullptr && *out != '\0') {
    const std::filesystem::path path(out);
    if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
    std::ofstream file(path, std::ios::trunc);
    file << lines;
    file.close();
    ASSERT_TRUE(file.good()) << "cannot write " << out;
  }
}

}  // namespace
}  // namespace ebike::cvt
