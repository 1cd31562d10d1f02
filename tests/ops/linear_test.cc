// Linear: y = x W^T + b (store, accumulate, exact-erf GELU) matches a naive double triple loop for odd shapes
// and strides, leaves the stride padding alone, and is bitwise identical for any thread count.
#include "core/ops/linear.h"

#include <cmath>
#include <cstring>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/io/model_bundle.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

constexpr float kTol = 1e-4f;
constexpr float kSentinel = 12345.0f;

std::vector<float> RandomVector(size_t n, Rng& rng) {
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng.Uniform() * 2.0 - 1.0);
  return v;
}

io::LinearWeights RandomWeights(int out, int in, bool bias, Rng& rng) {
  io::LinearWeights w;
  w.out = out;
  w.in = in;
  w.w = RandomVector(static_cast<size_t>(out) * in, rng);
  if (bias) w.b = RandomVector(out, rng);
  return w;
}

double NaiveGelu(double v) { return 0.5 * v * (1.0 + std::erf(v / std::sqrt(2.0))); }

// The reference: y (m, out) with stride ldy given its initial contents.
std::vector<double> NaiveLinear(const std::vector<float>& x, int64_t m, int64_t ldx,
                                const io::LinearWeights& w, const std::vector<float>& y0, int64_t ldy,
                                Epilogue epilogue) {
  std::vector<double> y(y0.begin(), y0.end());
  for (int64_t r = 0; r < m; ++r) {
    for (int o = 0; o < w.out; ++o) {
      double acc = w.b.empty() ? 0.0 : w.b[o];
      for (int k = 0; k < w.in; ++k) acc += static_cast<double>(x[r * ldx + k]) * w.w[o * w.in + k];
      double& dst = y[r * ldy + o];
      switch (epilogue) {
        case Epilogue::kStore:
          dst = acc;
          break;
        case Epilogue::kAccumulate:
          dst += acc;
          break;
        case Epilogue::kGelu:
          dst = NaiveGelu(acc);
          break;
      }
    }
  }
  return y;
}

struct LinearCase {
  int64_t m;
  bool bias;
  Epilogue epilogue;
};

class LinearVsNaiveTest : public testing::TestWithParam<LinearCase> {};

TEST_P(LinearVsNaiveTest, MatchesNaiveTripleLoop) {
  const LinearCase c = GetParam();
  const int in = 37, out = 19;
  const int64_t ldx = in + 3, ldy = out + 5;  // strided rows: the padding must stay untouched
  Rng rng(1000 + c.m);
  const io::LinearWeights w = RandomWeights(out, in, c.bias, rng);
  const std::vector<float> x = RandomVector(static_cast<size_t>(c.m * ldx), rng);
  std::vector<float> y = RandomVector(static_cast<size_t>(c.m * ldy), rng);
  for (int64_t r = 0; r < c.m; ++r)
    for (int64_t j = out; j < ldy; ++j) y[r * ldy + j] = kSentinel;
  const std::vector<float> y0 = y;
  const std::vector<double> expected = NaiveLinear(x, c.m, ldx, w, y0, ldy, c.epilogue);

  ComputePool pool(2);
  Linear(pool, x.data(), c.m, ldx, w, y.data(), ldy, c.epilogue);
  for (int64_t r = 0; r < c.m; ++r) {
    for (int64_t j = 0; j < ldy; ++j) {
      if (j < out) {
        ASSERT_NEAR(y[r * ldy + j], expected[r * ldy + j], kTol) << "row " << r << " col " << j;
      } else {
        ASSERT_EQ(y[r * ldy + j], kSentinel) << "padding overwritten at row " << r << " col " << j;
      }
    }
  }

  // The single-threaded entry point computes the same thing.
  std::vector<float> y_rows = y0;
  LinearRows(x.data(), c.m, ldx, w, y_rows.data(), ldy, c.epilogue);
  for (int64_t r = 0; r < c.m; ++r)
    for (int j = 0; j < out; ++j) ASSERT_NEAR(y_rows[r * ldy + j], expected[r * ldy + j], kTol);
}

std::vector<LinearCase> AllCases() {
  std::vector<LinearCase> cases;
  for (int64_t m : {1, 5, 97, 200})
    for (bool bias : {false, true})
      for (Epilogue e : {Epilogue::kStore, Epilogue::kAccumulate, Epilogue::kGelu})
        cases.push_back({m, bias, e});
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Shapes, LinearVsNaiveTest, testing::ValuesIn(AllCases()),
                         [](const testing::TestParamInfo<LinearCase>& info) {
                           const char* e = info.param.epilogue == Epilogue::kStore        ? "Store"
                                           : info.param.epilogue == Epilogue::kAccumulate ? "Accumulate"
                                                                                          : "Gelu";
                           return absl::StrCat("M", info.param.m, info.param.bias ? "Bias" : "NoBias", e);
                         });

TEST(LinearTest, BitwiseIdenticalForAnyThreadCount) {
  // 500 rows span six fixed row blocks, so the threads really split the work.
  const int64_t m = 500;
  const int in = 65, out = 130;
  Rng rng(7);
  const io::LinearWeights w = RandomWeights(out, in, true, rng);
  const std::vector<float> x = RandomVector(static_cast<size_t>(m * in), rng);
  const std::vector<float> y_init = RandomVector(static_cast<size_t>(m * out), rng);
  for (Epilogue e : {Epilogue::kStore, Epilogue::kAccumulate, Epilogue::kGelu}) {
    std::vector<std::vector<float>> results;
    for (int threads : {1, 2, 4}) {
      ComputePool pool(threads);
      std::vector<float> y = y_init;
      Linear(pool, x.data(), m, in, w, y.data(), out, e);
      results.push_back(std::move(y));
    }
    EXPECT_EQ(std::memcmp(results[0].data(), results[1].data(), results[0].size() * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(results[0].data(), results[2].data(), results[0].size() * sizeof(float)), 0);
  }
}

TEST(LinearTest, ZeroRowsIsANoOp) {
  Rng rng(3);
  const io::LinearWeights w = RandomWeights(4, 3, true, rng);
  std::vector<float> y = {kSentinel};
  ComputePool pool(2);
  Linear(pool, nullptr, 0, 3, w, y.data(), 4, Epilogue::kStore);
  EXPECT_EQ(y[0], kSentinel);
}

TEST(GeluTest, MatchesExactErfGelu) {
  std::vector<float> v = {-3.0f, -1.0f, -0.25f, 0.0f, 0.5f, 1.0f, 2.0f, 6.0f};
  const std::vector<float> in = v;
  GeluInPlace(v.data(), static_cast<int64_t>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) EXPECT_NEAR(v[i], NaiveGelu(in[i]), 1e-6) << "x = " << in[i];
  // Known values of x * Phi(x), distinguishing the exact form from the tanh approximation (0.841192).
  EXPECT_NEAR(v[5], 0.8413447f, 1e-6);
  EXPECT_NEAR(v[1], -0.1586553f, 1e-6);
}

}  // namespace
}  // namespace sparseplan
