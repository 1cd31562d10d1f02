// LayerNorm: LayerNormRows matches a naive double computation (strided, in place, large offsets), a constant
// row maps to beta, and the pooled LayerNorm equals the row kernel bitwise for any thread count.
#include "core/ops/norm.h"

#include <cmath>
#include <cstring>
#include <vector>

#include "core/io/model_bundle.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

std::vector<float> RandomVector(size_t n, Rng& rng, double lo = -1.0, double hi = 1.0) {
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(lo + (hi - lo) * rng.Uniform());
  return v;
}

io::NormWeights RandomNorm(int width, Rng& rng) {
  return {RandomVector(width, rng, 0.5, 1.5), RandomVector(width, rng, -0.5, 0.5)};
}

std::vector<double> NaiveLayerNorm(const std::vector<float>& x, int64_t m, int64_t ld,
                                   const io::NormWeights& w, double eps) {
  const int64_t d = static_cast<int64_t>(w.gamma.size());
  std::vector<double> y(x.begin(), x.end());
  for (int64_t r = 0; r < m; ++r) {
    double mean = 0;
    for (int64_t i = 0; i < d; ++i) mean += x[r * ld + i];
    mean /= d;
    double var = 0;
    for (int64_t i = 0; i < d; ++i) var += (x[r * ld + i] - mean) * (x[r * ld + i] - mean);
    var /= d;  // biased, as torch.nn.LayerNorm
    for (int64_t i = 0; i < d; ++i)
      y[r * ld + i] = (x[r * ld + i] - mean) / std::sqrt(var + eps) * w.gamma[i] + w.beta[i];
  }
  return y;
}

TEST(LayerNormRowsTest, MatchesNaiveDoubleComputation) {
  const int64_t m = 7, width = 33, ld = 40;
  const float eps = 1e-5f;
  Rng rng(11);
  const io::NormWeights w = RandomNorm(width, rng);
  std::vector<float> x = RandomVector(static_cast<size_t>(m * ld), rng, -3.0, 3.0);
  // One row far from zero with a small spread: the two-pass mean/variance must not lose it.
  for (int64_t i = 0; i < width; ++i) x[3 * ld + i] = 100.0f + x[3 * ld + i] * 0.1f;
  const std::vector<double> expected = NaiveLayerNorm(x, m, ld, w, eps);
  std::vector<float> y(x.size(), -777.0f);
  LayerNormRows(x.data(), m, ld, w, eps, y.data());
  for (int64_t r = 0; r < m; ++r) {
    for (int64_t i = 0; i < ld; ++i) {
      if (i < width) {
        ASSERT_NEAR(y[r * ld + i], expected[r * ld + i], 1e-4) << "row " << r << " col " << i;
      } else {
        ASSERT_EQ(y[r * ld + i], -777.0f) << "stride padding written at row " << r;
      }
    }
  }
}

TEST(LayerNormRowsTest, InPlaceEqualsOutOfPlace) {
  const int64_t m = 5, width = 16;
  Rng rng(12);
  const io::NormWeights w = RandomNorm(width, rng);
  std::vector<float> x = RandomVector(static_cast<size_t>(m * width), rng);
  std::vector<float> y(x.size());
  LayerNormRows(x.data(), m, width, w, 1e-6f, y.data());
  LayerNormRows(x.data(), m, width, w, 1e-6f, x.data());
  EXPECT_EQ(x, y);
}

TEST(LayerNormRowsTest, ConstantRowMapsToBeta) {
  const int width = 8;
  Rng rng(13);
  const io::NormWeights w = RandomNorm(width, rng);
  std::vector<float> x(width, 4.25f), y(width);
  LayerNormRows(x.data(), 1, width, w, 1e-5f, y.data());
  for (int i = 0; i < width; ++i) EXPECT_NEAR(y[i], w.beta[i], 1e-6);
}

TEST(LayerNormRowsTest, EpsilonEntersTheDenominator) {
  // Row [-1, 1]: mean 0, variance 1, so y = x / sqrt(1 + eps) with unit gamma, zero beta.
  io::NormWeights w{{1.0f, 1.0f}, {0.0f, 0.0f}};
  std::vector<float> x = {-1.0f, 1.0f}, y(2);
  LayerNormRows(x.data(), 1, 2, w, 0.25f, y.data());
  EXPECT_NEAR(y[1], 1.0 / std::sqrt(1.25), 1e-6);
  EXPECT_NEAR(y[0], -1.0 / std::sqrt(1.25), 1e-6);
}

TEST(LayerNormTest, PooledEqualsRowKernelBitwise) {
  const int64_t m = 300, width = 50;  // 300 rows: three row blocks
  Rng rng(14);
  const io::NormWeights w = RandomNorm(width, rng);
  const std::vector<float> x = RandomVector(static_cast<size_t>(m * width), rng, -2.0, 2.0);
  std::vector<float> reference(x.size());
  LayerNormRows(x.data(), m, width, w, 1e-5f, reference.data());
  for (int threads : {1, 3}) {
    ComputePool pool(threads);
    std::vector<float> y(x.size());
    LayerNorm(pool, x.data(), m, width, w, 1e-5f, y.data());
    EXPECT_EQ(std::memcmp(y.data(), reference.data(), y.size() * sizeof(float)), 0) << threads << " threads";
  }
}

}  // namespace
}  // namespace sparseplan
