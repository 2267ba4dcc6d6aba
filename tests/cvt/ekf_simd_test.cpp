// The AVX-512 kernels of the fixed CVT EKF (ebike/fixed/cvt/ekf_simd.hpp) against the generic
// kernels they replace: integer arithmetic, so the results must be bit for bit equal, on random
// and edge operands (saturation included) and on whole filter runs (the path forced with
// detail::EkfKernelAccess). Skipped where the CPU has no AVX-512 (the generic path is then the
// only one) and on targets without the vector path (aarch64, armhf cross builds).
#include "ebike/fixed/cvt/ekf_simd.hpp"

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>

#include "ebike/cvt/ekf.hpp"
#include "ebike/fixed/cvt/ekf.hpp"
#include "ebike/fixed/host/cvt_ekf_convert.hpp"
#include "ekf_truth.hpp"

namespace ebike::cvt {
namespace {

namespace fc = ebike::fixed::cvt;
namespace fh = ebike::fixed::host;
using namespace ekf_test_support;  // NOLINT: the float tests' truth generator (ekf_truth.hpp)

constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();

class EkfSimdTest : public ::testing::Test {
 protected:
  void SetUp() override {
#if EBIKE_FIXED_EKF_SIMD
    if (!fc::detail::simd_supported()) GTEST_SKIP() << "no AVX-512 on this CPU";
#else
    GTEST_SKIP() << "no vector path on this target";
#endif
  }

 public:
  std::mt19937_64 rng_{20261212};
  // A signed value of a random bit length in [0, bits] (so that small and large magnitudes are
  // both common), bounded by +-limit.
  std::int64_t value(int bits, std::int64_t limit) {
    const int b = static_cast<int>(rng_() % static_cast<std::uint64_t>(bits + 1));
    std::int64_t v = b == 0 ? 0 : static_cast<std::int64_t>(rng_() >> (64 - b));
    if (v > limit) v = limit;
    return rng_() % 2 == 0 ? v : -v;
  }
};

#if EBIKE_FIXED_EKF_SIMD

// A symmetric P~ whose entries have random bit lengths up to `bits`, with edge values (0,
// +-kMax, +-2^62) mixed in (clipped to +-limit).
fc::EkfMatrix random_symmetric(EkfSimdTest& t, std::mt19937_64& rng, int bits, std::int64_t limit,
                               bool edges = true) {
  fc::EkfMatrix p{};
  const std::array<std::int64_t, 5> edge{0, kMax, -kMax, std::int64_t{1} << 62,
                                         -(std::int64_t{1} << 62)};
  for (std::size_t i = 0; i < fc::kEkfStates; ++i)
    for (std::size_t j = i; j < fc::kEkfStates; ++j) {
      std::int64_t v = t.value(bits, limit);
      if (edges && rng() % 8 == 0) {
        v = edge[rng() % edge.size()];
        if (v > limit) v = limit;
        if (v < -limit) v = -limit;
      }
      p[i][j] = v;
      p[j][i] = v;
    }
  return p;
}

// GIVEN random Joseph operands (31-bit mantissas, gains up to 2^31 - 1, every shift 0..63,
// pinned states with zero operands) and random P~ including entries at +-(2^63 - 1) WHEN the
// generic and the AVX-512 rank-two kernels update copies of the same P~ THEN the two matrices
// are equal in every entry, and saturation was exercised
TEST_F(EkfSimdTest, JosephKernelsAgreeBitForBit) {
  int saturated = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    fc::EkfMatrix p = random_symmetric(*this, rng_, 63, kMax);
    // Every other trial: full-length mantissas and small shifts, i.e. terms near 2^62 that
    // saturate against entries near +-(2^63 - 1).
    const bool big = trial % 2 == 1;
    const std::uint64_t smax = big ? 3 : 64;
    const auto mant = [this, big] {  // big: 31 significant bits
      if (!big) return value(31, 0x7FFFFFFF);
      const auto m = static_cast<std::int64_t>((rng_() >> 34) | 0x40000000U);
      return rng_() % 2 == 0 ? m : -m;
    };
    fc::detail::JosephOperands o{};
    for (std::size_t i = 0; i < fc::kEkfStates; ++i) {
      if (rng_() % 6 == 0) continue;  // pinned: all zero
      o.um[i] = mant();
      o.zm[i] = mant();
      o.k[i] = mant();
      o.us[i] = static_cast<std::int64_t>(rng_() % smax);
      o.zs[i] = static_cast<std::int64_t>(rng_() % smax);
      o.uh[i] = o.us[i] > 0 ? std::int64_t{1} << (o.us[i] - 1) : 0;
      o.zh[i] = o.zs[i] > 0 ? std::int64_t{1} << (o.zs[i] - 1) : 0;
    }
    fc::EkfMatrix a = p, b = p;
    fc::detail::joseph_rank2_generic(a, o);
    fc::detail::joseph_rank2_avx512(b, o);
    for (std::size_t i = 0; i < fc::kEkfStates; ++i)
      for (std::size_t j = 0; j < fc::kEkfStates; ++j) {
        ASSERT_EQ(a[i][j], b[i][j]) << "trial " << trial << " (" << i << ", " << j << ")";
        if (i <= j && (a[i][j] == kMax || a[i][j] == -kMax) && p[i][j] != a[i][j]) ++saturated;
      }
  }
  std::printf("Joseph kernels: %d saturated entries compared\n", saturated);
  EXPECT_GT(saturated, 100);
}

// GIVEN random u~, z~ of every bit length up to 2^63 - 1, gains up to 2^31 - 1, random live
// masks and covariance-gain shifts 0..63, random P~ of every bit length and its bound unknown,
// exact or loose WHEN the generic and the AVX-512 fast paths of Ekf::joseph() (the decision,
// the split into mantissas and the rank-two correction, saturating or proved not to overflow)
// run THEN both take the same decision, the matrices are equal in every entry and the kernel
// returns the new P~'s bound, accepted and declined updates both occurring
TEST_F(EkfSimdTest, JosephUpdatesAgreeBitForBit) {
  int accepted = 0, declined = 0, small = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const int sh = static_cast<int>(rng_() % 64);
    const int ubits = static_cast<int>(rng_() % 64);
    fc::EkfVector u{}, z{};
    std::array<std::int32_t, fc::kEkfStates> kq{};
    for (std::size_t i = 0; i < fc::kEkfStates; ++i) {
      u[i] = value(ubits, kMax);
      z[i] = value(ubits, kMax);
      kq[i] = static_cast<std::int32_t>(value(31, 0x7FFFFFFF));
    }
    const auto live = static_cast<std::uint32_t>(rng_() % 1024U) | (trial % 3 == 0 ? 1023U : 0U);
    // P~ of every bit length too, so that the AVX-512 kernel's proof of no overflow (P~ below
    // 2^62, terms below 2^61) holds on some updates and fails on others near its edges.
    const int pbits = trial % 2 == 0 ? 63 : static_cast<int>(rng_() % 64);
    fc::EkfMatrix a = random_symmetric(*this, rng_, pbits, kMax, trial % 4 != 1), b = a;
    const bool ga = fc::detail::joseph_update_generic(a, u, z, kq, {live, sh});
    // The P~ bound: unknown, exact (the OR over the upper triangle) or a loose one.
    std::int64_t mag = -1;
    if (trial % 3 != 0) {
      mag = 0;
      for (std::size_t i = 0; i < fc::kEkfStates; ++i)
        for (std::size_t j = i; j < fc::kEkfStates; ++j) mag |= a[i][j] < 0 ? -a[i][j] : a[i][j];
      if (trial % 3 == 2) mag |= std::int64_t{1} << (rng_() % 63);
    }
    const bool gb = fc::detail::joseph_update_avx512(b, u, z, kq, {live, sh}, mag);
    ASSERT_EQ(ga, gb) << "trial " << trial;
    (ga ? accepted : declined) += 1;
    std::int64_t out = 0;
    for (std::size_t i = 0; i < fc::kEkfStates; ++i)
      for (std::size_t j = 0; j < fc::kEkfStates; ++j) {
        ASSERT_EQ(a[i][j], b[i][j]) << "trial " << trial << " (" << i << ", " << j << ")";
        if (j >= i) out |= b[i][j] < 0 ? -b[i][j] : b[i][j];
      }
    if (gb) {
      ASSERT_EQ(mag, out) << "trial " << trial;  // the bound handed to the next update
      if (out < (std::int64_t{1} << 60)) ++small;
    }
  }
  EXPECT_GT(small, 100);     // coverage: updates on a P~ small enough for the unsaturated kernel
  EXPECT_GT(accepted, 200);  // coverage: both branches, each at least 5 % of the trials
  EXPECT_GT(declined, 200);
}

// GIVEN updates at the edge of the AVX-512 kernel's no-overflow proof (|u~|, |z~| of 29 + sh or
// 30 + sh bits, full 30- or 31-bit gains, P~ entries of 61 to 63 bits, +-(2^63 - 1) mixed in on
// some trials, the P~ bound unknown or exact) WHEN the generic and the AVX-512 fast paths of Ekf::joseph()
// run THEN the matrices are equal in every entry, with saturated entries occurring (a kernel
// that dropped the saturation without the proof would differ there)
TEST_F(EkfSimdTest, JosephUpdatesAgreeAtTheOverflowBound) {
  const auto full = [this](int bits) {  // exactly `bits` significant bits, random sign
    const std::int64_t top = std::int64_t{1} << (bits - 1);
    const std::int64_t v = top | static_cast<std::int64_t>(rng_() >> (65 - bits));
    return rng_() % 2 == 0 ? v : -v;
  };
  int accepted = 0, saturated = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int sh = static_cast<int>(rng_() % 33);
    const int ub = sh + 29 + static_cast<int>(rng_() % 2);
    fc::EkfVector u{}, z{};
    std::array<std::int32_t, fc::kEkfStates> kq{};
    for (std::size_t i = 0; i < fc::kEkfStates; ++i) {
      u[i] = full(ub - static_cast<int>(rng_() % 3));
      z[i] = full(ub - static_cast<int>(rng_() % 3));
      kq[i] = static_cast<std::int32_t>(full(31 - static_cast<int>(rng_() % 2)));
    }
    const int pb = 61 + static_cast<int>(rng_() % 3);
    fc::EkfMatrix a{};
    for (std::size_t i = 0; i < fc::kEkfStates; ++i)
      for (std::size_t j = i; j < fc::kEkfStates; ++j) {
        std::int64_t v = full(pb);
        // +-kMax on every fourth trial only: one such entry sets the bound to kMax.
        if (trial % 4 == 1 && rng_() % 4 == 0) v = rng_() % 2 == 0 ? kMax : -kMax;
        a[i][j] = v;
        a[j][i] = v;
      }
    const fc::EkfMatrix p = a;
    fc::EkfMatrix b = a;
    std::int64_t mag = -1;
    if (trial % 2 == 0) {
      mag = 0;
      for (std::size_t i = 0; i < fc::kEkfStates; ++i)
        for (std::size_t j = i; j < fc::kEkfStates; ++j) mag |= a[i][j] < 0 ? -a[i][j] : a[i][j];
    }
    const std::uint32_t live = trial % 3 == 0 ? 1023U : static_cast<std::uint32_t>(rng_() % 1024U);
    const bool ga = fc::detail::joseph_update_generic(a, u, z, kq, {live, sh});
    const bool gb = fc::detail::joseph_update_avx512(b, u, z, kq, {live, sh}, mag);
    ASSERT_EQ(ga, gb) << "trial " << trial;
    accepted += ga ? 1 : 0;
    for (std::size_t i = 0; i < fc::kEkfStates; ++i)
      for (std::size_t j = 0; j < fc::kEkfStates; ++j) {
        ASSERT_EQ(a[i][j], b[i][j]) << "trial " << trial << " (" << i << ", " << j << ")";
        if (i <= j && (a[i][j] == kMax || a[i][j] == -kMax) && p[i][j] != a[i][j]) ++saturated;
      }
  }
  EXPECT_GT(accepted, 1500);  // |u~|, |z~| < 2^(31 + sh): every trial is accepted
  EXPECT_GT(saturated, 100);
}

// GIVEN random u~ of every bit length, innovation variances s~ > 0 with their normalisation n
// and reciprocals R (the 32-bit R32 clamped on some), random live and active masks, P~ of every
// bit length and its bound unknown, exact or loose WHEN update_scalar()'s gains and the Joseph
// update run as one kernel (gains_joseph_avx512) and as the two kernels it fuses THEN the
// shift, the decision, K, z~, P~ and the returned bound are equal, with the gains declining
// (t > 64), the Joseph update declining and both accepting each occurring
TEST_F(EkfSimdTest, FusedGainsAndJosephMatchTheSeparateKernels) {
  int applied = 0, joseph_declined = 0, gains_declined = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const int ubits = static_cast<int>(rng_() % 64);
    fc::EkfVector u{};
    for (std::size_t i = 0; i < fc::kEkfStates; ++i) u[i] = value(ubits, kMax);
    std::int64_t s = value(63, kMax);
    s = s < 0 ? -s : s;
    if (s == 0) s = 1;
    const int n = std::countl_zero(static_cast<std::uint64_t>(s)) - 1;
    const std::uint64_t big_r = trial % 5 == 0 ? rng_() | (std::uint64_t{1} << 63)
                                               : (rng_() >> 2) | (std::uint64_t{1} << 62);
    const auto live = static_cast<std::uint32_t>(rng_() % 1024U) | (trial % 3 == 0 ? 1023U : 0U);
    const auto active =
        live & static_cast<std::uint32_t>(rng_() % 1024U | (trial % 2 ? 1023U : 0U));
    const fc::detail::GainInputs in{active, n, big_r, s, live};
    const int pbits = trial % 2 == 0 ? 63 : static_cast<int>(rng_() % 64);
    fc::EkfMatrix pa = random_symmetric(*this, rng_, pbits, kMax, trial % 4 != 1), pb = pa;
    std::int64_t mag = -1;
    if (trial % 3 != 0) {
      mag = 0;
      for (std::size_t i = 0; i < fc::kEkfStates; ++i)
        for (std::size_t j = i; j < fc::kEkfStates; ++j) mag |= pa[i][j] < 0 ? -pa[i][j] : pa[i][j];
      if (trial % 3 == 2) mag |= std::int64_t{1} << (rng_() % 63);
    }
    std::int64_t mag_a = mag, mag_b = mag;
    std::array<std::int32_t, fc::kEkfStates> ka{}, kb{};
    fc::EkfVector za{}, zb{};
    const int sh = fc::detail::gains_avx512(u, in, ka, za);
    const bool ja = sh >= 0 && fc::detail::joseph_update_avx512(pa, u, za, ka, {live, sh}, mag_a);
    const fc::detail::GainsJoseph gj = fc::detail::gains_joseph_avx512(pb, u, in, kb, zb, mag_b);
    ASSERT_EQ(sh, gj.sh) << "trial " << trial;
    ASSERT_EQ(ja, gj.applied) << "trial " << trial;
    ASSERT_EQ(ka, kb) << "trial " << trial;
    ASSERT_EQ(za, zb) << "trial " << trial;
    ASSERT_EQ(pa, pb) << "trial " << trial;
    ASSERT_EQ(mag_a, mag_b) << "trial " << trial;
    (sh < 0 ? gains_declined : (ja ? applied : joseph_declined)) += 1;
  }
  std::printf("fused gains + Joseph: %d applied, %d Joseph declined, %d gains declined\n", applied,
              joseph_declined, gains_declined);
  EXPECT_GT(applied, 200);  // coverage: every outcome of the fused kernel
  EXPECT_GT(joseph_declined, 200);
  EXPECT_GT(gains_declined, 20);
}

// A value drawn from the edges of the Q31.32 range (0, +-1, +-kMax, +-2^62, +-2^32) or of a
// random bit length.
std::int64_t edge_or_value(EkfSimdTest& t, std::mt19937_64& rng) {
  const std::array<std::int64_t, 9> edge{0,
                                         1,
                                         -1,
                                         kMax,
                                         -kMax,
                                         std::int64_t{1} << 62,
                                         -(std::int64_t{1} << 62),
                                         std::int64_t{1} << 32,
                                         -(std::int64_t{1} << 32)};
  return rng() % 3 == 0 ? edge[rng() % edge.size()] : t.value(63, kMax);
}

// GIVEN edge operands (u~, x at 0, +-1, +-kMax, +-2^62, +-2^32 or of any bit length; gain
// mantissas 0, 2^31, 2^32 - 1; state shifts around [33, 64]; s~ from 1 to kMax with R from
// 2^62 to 2^64 - 1, so that t > 64, every mul_u32 / mul_s32 branch and their saturation
// occur) and random masks WHEN update_scalar()'s state step and gains run as the generic loops
// and as the AVX-512 kernels THEN both decline together, or x, K, z~ and sh are equal
TEST_F(EkfSimdTest, UpdatePassKernelsAgreeOnEdgeOperands) {
  int steps = 0, gains = 0, declined = 0;
  const std::array<std::uint32_t, 4> w_edge{0U, 1U, 0x80000000U, 0xFFFFFFFFU};
  for (int trial = 0; trial < 4000; ++trial) {
    fc::EkfVector u{}, x{};
    for (std::size_t i = 0; i < fc::kEkfStates; ++i) {
      u[i] = edge_or_value(*this, rng_);
      x[i] = edge_or_value(*this, rng_);
    }
    const auto active = static_cast<std::uint32_t>(rng_() % 1024U);
    const std::uint32_t w =
        trial % 2 == 0 ? w_edge[rng_() % w_edge.size()] : static_cast<std::uint32_t>(rng_());
    const int shift_base = 20 + static_cast<int>(rng_() % 50);  // shifts from 20 + c_i
    const std::int64_t nu_sign = rng_() % 2 == 0 ? 0 : -1;
    fc::EkfVector xa = x, xb = x;
    const bool sa = fc::detail::state_step_generic(xa, u, active, nu_sign, w, shift_base);
    const bool sb = fc::detail::state_step_avx512(xb, u, active, nu_sign, w, shift_base);
    ASSERT_EQ(sa, sb) << "trial " << trial;
    ASSERT_EQ(xa, xb) << "trial " << trial;
    steps += sa ? 1 : 0;
    std::int64_t s = edge_or_value(*this, rng_);
    s = s < 0 ? -s : s;
    if (s == 0) s = 1;
    const int n = std::countl_zero(static_cast<std::uint64_t>(s)) - 1;
    const std::uint64_t big_r =
        trial % 3 == 0 ? ~std::uint64_t{0} : (rng_() >> 1) | (std::uint64_t{1} << 62);
    const fc::detail::GainInputs in{active, n, big_r, s, 0};
    std::array<std::int32_t, fc::kEkfStates> ka{}, kb{};
    fc::EkfVector za{}, zb{};
    const int ga = fc::detail::gains_generic(u, in, ka, za);
    const int gb = fc::detail::gains_avx512(u, in, kb, zb);
    ASSERT_EQ(ga, gb) << "trial " << trial;
    ASSERT_EQ(ka, kb) << "trial " << trial;
    ASSERT_EQ(za, zb) << "trial " << trial;
    (ga >= 0 ? gains : declined) += 1;
  }
  EXPECT_GT(steps, 400);  // coverage: the state step taken and declined, the gains both ways
  EXPECT_LT(steps, 3600);
  EXPECT_GT(gains, 400);
  EXPECT_GT(declined, 100);
}

// Random rows of hA~ (shifts 33..64, signed 31-bit mantissas, any column), beta' on rows 0, 1
// or not, and random P~.
struct Rows {
  fc::detail::FRows fe{};
  std::array<std::uint32_t, 4> fn{};
  std::array<fc::detail::FEntry, 2> fb{};
};
Rows random_rows(EkfSimdTest& t, std::mt19937_64& rng) {
  Rows r;
  for (std::size_t i = 0; i < 4; ++i) {
    r.fn[i] = static_cast<std::uint32_t>(rng() % (fc::kEkfStates + 1));
    for (std::uint32_t e = 0; e < r.fn[i]; ++e)
      r.fe[i][e] = fc::detail::FEntry{static_cast<std::int32_t>(t.value(31, 0x7FFFFFFF)),
                                      33 + static_cast<int>(rng() % 32),
                                      static_cast<std::uint32_t>(rng() % fc::kEkfStates)};
  }
  for (auto& f : r.fb)
    if (rng() % 2 == 0)
      f = fc::detail::FEntry{static_cast<std::int32_t>(t.value(31, 0x7FFFFFFF)),
                             33 + static_cast<int>(rng() % 32), 0};
  return r;
}

// GIVEN random hA~ rows and P~ entries of every bit length (inside the fast path's 2^57 bound
// and beyond it) WHEN the generic and the AVX-512 first stages of the covariance prediction
// run THEN T~ is equal in every entry and both return the same bound decision, true and false
// both occurring
TEST_F(EkfSimdTest, PropagateRowKernelsAgreeBitForBit) {
  int inside = 0, outside = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const bool beyond = trial % 2 == 1;
    const fc::EkfMatrix p =
        beyond ? random_symmetric(*this, rng_, 63, kMax)
               : random_symmetric(*this, rng_, 57, (std::int64_t{1} << 57) - 1, false);
    const Rows r = random_rows(*this, rng_);
    std::array<fc::EkfVector, 4> ta{}, tb{};
    const bool a = fc::detail::propagate_rows_generic(p, ta, r.fe, r.fn, r.fb);
    const bool b = fc::detail::propagate_rows_avx512(p, tb, r.fe, r.fn, r.fb);
    ASSERT_EQ(a, b) << "trial " << trial;
    (a ? inside : outside) += 1;
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t j = 0; j < fc::kEkfStates; ++j)
        ASSERT_EQ(ta[i][j], tb[i][j]) << "trial " << trial << " (" << i << ", " << j << ")";
  }
  EXPECT_GT(inside, 100);
  EXPECT_GT(outside, 100);
}

// Two filters on one stream, one forced to the generic kernels; every observable compared.
void expect_same(const fc::Ekf& g, const fc::Ekf& v, const fc::Estimate& eg, const fc::Estimate& ev,
                 int step) {
  ASSERT_EQ(g.state(), v.state()) << "step " << step;
  ASSERT_EQ(g.scaled_covariance(), v.scaled_covariance()) << "step " << step;
  ASSERT_EQ(g.last_nis(), v.last_nis()) << "step " << step;
  ASSERT_EQ(g.latched_faults(), v.latched_faults()) << "step " << step;
  ASSERT_EQ(g.mode(), v.mode()) << "step " << step;
  ASSERT_EQ(g.rebase_count(), v.rebase_count()) << "step " << step;
  ASSERT_EQ(eg.fault_bits, ev.fault_bits) << "step " << step;
  ASSERT_EQ(eg.cyclist_torque_nm.raw(), ev.cyclist_torque_nm.raw()) << "step " << step;
  ASSERT_EQ(eg.crank_angle.raw(), ev.crank_angle.raw()) << "step " << step;
  ASSERT_EQ(eg.wheel_speed_rad_s.raw(), ev.wheel_speed_rad_s.raw()) << "step " << step;
  ASSERT_EQ(eg.gradient_rad.raw(), ev.gradient_rad.raw()) << "step " << step;
  ASSERT_EQ(eg.valid, ev.valid) << "step " << step;
}

// GIVEN each scheme (explicit, implicit Euler, Tustin), with and without MG2, re-basing above
// 40 rad, on a ride through standstill, sine mode and back (MG2 dropping out every 7th sample,
// dt jitter) followed by hostile samples (NaN, +-inf, 1e300, bad dt: the saturating and
// clamping paths) WHEN one filter runs the AVX-512 kernels and its twin the generic ones THEN
// state, P~, NIS, faults, modes and estimates are bit for bit equal on every step, and the
// vector path was the one the filter chose by itself
TEST_F(EkfSimdTest, WholeFilterRunsAreBitIdentical) {
  const std::array<Discretisation, 3> schemes{
      Discretisation::kExplicitEuler, Discretisation::kImplicitEuler, Discretisation::kTustin};
  for (const Discretisation scheme : schemes)
    for (const bool mg2 : {true, false}) {
      EkfConfig cfg;
      cfg.scheme = scheme;
      cfg.drivetrain.mg2_fitted = mg2;
      cfg.rebase_above_rad = 40.0;
      fc::Ekf vec(fh::to_fixed(cfg)), gen(fh::to_fixed(cfg));
      ASSERT_TRUE(fc::detail::EkfKernelAccess::uses_simd(vec));  // its own choice
      fc::detail::EkfKernelAccess::use_simd(gen, false);
      ASSERT_FALSE(fc::detail::EkfKernelAccess::uses_simd(gen));
      StressRide ride(cfg.drivetrain, 4000);  // hostile tail from 3200
      for (int i = 0; i < 4000; ++i) {
        const fh::FixedEkfInput in = fh::to_fixed_ekf_input(ride.next());
        const fc::Estimate ev = vec.step(in.m, in.invalid);
        const fc::Estimate eg = gen.step(in.m, in.invalid);
        expect_same(gen, vec, eg, ev, i);
        if (HasFatalFailure()) return;
      }
      EXPECT_GT(vec.rebase_count(), 0U);
      EXPECT_EQ(vec.mode(), gen.mode());
    }
}

// GIVEN each scheme with MG2 on a shorter ride of the same kind (hostile tail included) WHEN
// the vector filter runs with a random subset of its update passes (measurement row, state
// step, gains, Joseph) forced back to the generic loops on every step, i.e. each generic loop
// between vector passes on the upper-triangle P~ (the row's below-diagonal reads, the Joseph
// loops after and before vector updates, the gains loop before the vector Joseph) THEN every
// observable is bit for bit the generic filter's on every step
TEST_F(EkfSimdTest, EachUpdatePassFallsBackBitIdentically) {
  const std::array<Discretisation, 3> schemes{
      Discretisation::kExplicitEuler, Discretisation::kImplicitEuler, Discretisation::kTustin};
  const std::array<double, 3> bad{std::numeric_limits<double>::quiet_NaN(),
                                  std::numeric_limits<double>::infinity(), 1e300};
  for (const Discretisation scheme : schemes) {
    EkfConfig cfg;
    cfg.scheme = scheme;
    cfg.drivetrain.mg2_fitted = true;
    cfg.rebase_above_rad = 40.0;
    fc::Ekf vec(fh::to_fixed(cfg)), gen(fh::to_fixed(cfg));
    fc::detail::EkfKernelAccess::use_simd(gen, false);
    Ride ride(cfg.drivetrain, 0.2, 13);
    ride.hold_speed_mps = 5.0;
    std::mt19937 rng(5);
    for (int i = 0; i < 1500; ++i) {
      ride.rider.offset_nm = i < 400 ? 5.0 : 30.0;
      ride.rider.max_nm = i < 400 ? 0.0 : 60.0;
      Measurement m = ride.step(1e-3);
      if (i % 7 == 3) m.mg2_valid = false;
      if (i >= 1250) {  // hostile tail
        double* fields[] = {&m.crank_angle_rad, &m.mg1_angle_rad, &m.mg1_speed_rad_s,
                            &m.mg1_torque_nm, &m.mg2_torque_nm};
        const double v = bad[rng() % bad.size()];
        *fields[rng() % 5] = rng() % 2 == 0 ? v : -v;
      }
      fc::detail::EkfKernelAccess::disable_passes(vec, static_cast<std::uint32_t>(rng() % 16U));
      const fh::FixedEkfInput in = fh::to_fixed_ekf_input(m);
      const fc::Estimate ev = vec.step(in.m, in.invalid);
      const fc::Estimate eg = gen.step(in.m, in.invalid);
      expect_same(gen, vec, eg, ev, i);
      if (HasFatalFailure()) return;
    }
  }
}

#endif

}  // namespace
}  // namespace ebike::cvt
