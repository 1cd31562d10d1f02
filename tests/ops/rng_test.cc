// Rng: the SplitMix64 stream the PyTorch reference reproduces (pinned output values), the documented
// Uniform / UniformInt / Normal derivations, their ranges and moments, and seed reproducibility.
#include "core/ops/rng.h"

#include <cmath>
#include <cstdint>
#include <vector>

#include "gtest/gtest.h"

namespace sparseplan {
namespace {

TEST(RngTest, MatchesSplitMix64ReferenceValues) {
  // Computed with an independent Python SplitMix64.
  Rng zero(0);
  EXPECT_EQ(zero.Next(), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(zero.Next(), 0x6E789E6AA1B965F4ull);
  EXPECT_EQ(zero.Next(), 0x06C45D188009454Full);
  Rng answer(42);
  EXPECT_EQ(answer.Next(), 0xBDD732262FEB6E95ull);
  EXPECT_EQ(answer.Next(), 0x28EFE333B266F103ull);
  EXPECT_EQ(answer.state(), 42 + 2 * 0x9E3779B97F4A7C15ull);
}

TEST(RngTest, DerivedDrawsFollowTheDocumentedFormulas) {
  Rng a(5), b(5);
  for (int i = 0; i < 100; ++i) {
    const uint64_t raw = b.Next();
    ASSERT_EQ(a.Uniform(), static_cast<double>(raw >> 11) * 0x1.0p-53);
  }
  for (uint64_t n : {3ull, 196ull, 1000003ull}) {
    const uint64_t raw = b.Next();
    EXPECT_EQ(a.UniformInt(n), raw % n);
  }
  // Normal consumes exactly two draws: U1 then U2.
  const double u1 = 1.0 - static_cast<double>(b.Next() >> 11) * 0x1.0p-53;
  const double u2 = static_cast<double>(b.Next() >> 11) * 0x1.0p-53;
  EXPECT_DOUBLE_EQ(a.Normal(), std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2));
  EXPECT_EQ(a.state(), b.state());
}

TEST(RngTest, UniformBetweenBoundsIsOneScaledDraw) {
  Rng a(11), b(11);
  for (int i = 0; i < 1000; ++i) {
    const double lo = -0.25 * (i % 9), hi = 0.5 * (i % 4) + 0.125;
    const double u = b.Uniform();
    ASSERT_EQ(a.Uniform(lo, hi), lo + (hi - lo) * u);
  }
  EXPECT_EQ(a.state(), b.state());
}

TEST(RngTest, UniformIntStaysInRange) {
  Rng rng(7);
  for (uint64_t n : {1ull, 2ull, 7ull, 196ull, 1ull << 40}) {
    std::vector<int> seen(std::min<uint64_t>(n, 8), 0);
    for (int i = 0; i < 5000; ++i) {
      const uint64_t v = rng.UniformInt(n);
      ASSERT_LT(v, n);
      if (v < seen.size()) ++seen[v];
    }
    if (n <= 8) {
      for (uint64_t v = 0; v < n; ++v)
        EXPECT_GT(seen[v], 0) << "value " << v << " of " << n << " never drawn";
    }
  }
}

TEST(RngTest, UniformIsInUnitInterval) {
  Rng rng(8);
  double lo = 1, hi = 0;
  for (int i = 0; i < 100000; ++i) {
    const double u = rng.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    lo = std::min(lo, u), hi = std::max(hi, u);
  }
  EXPECT_LT(lo, 1e-3);
  EXPECT_GT(hi, 1 - 1e-3);
}

TEST(RngTest, NormalHasZeroMeanUnitVariance) {
  Rng rng(9);
  constexpr int kN = 100000;
  double sum = 0, sq = 0;
  for (int i = 0; i < kN; ++i) {
    const double v = rng.Normal();
    ASSERT_TRUE(std::isfinite(v));
    sum += v, sq += v * v;
  }
  const double mean = sum / kN, var = sq / kN - mean * mean;
  EXPECT_NEAR(mean, 0.0, 0.02);
  EXPECT_NEAR(var, 1.0, 0.02);
}

TEST(RngTest, SameSeedSameStreamDifferentSeedDifferentStream) {
  Rng a(123), b(123), c(124);
  int equal_to_c = 0;
  for (int i = 0; i < 1000; ++i) {
    const uint64_t va = a.Next();
    ASSERT_EQ(va, b.Next());
    equal_to_c += va == c.Next();
  }
  EXPECT_EQ(equal_to_c, 0);
}

}  // namespace
}  // namespace sparseplan
