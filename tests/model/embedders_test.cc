// Embedders: per-dimension normalization of stacked vectors (dim innermost) and its inverse, in place or
// not, and the kernel-1 Conv1d embedding against a naive dot product with a strided output.
#include "core/model/embedders.h"

#include <vector>

#include "core/io/model_bundle.h"
#include "core/ops/rng.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

io::VectorInputConfig ActionConfig() {
  io::VectorInputConfig c;
  c.dim = 2;
  c.mean = {1.0f, -2.0f};
  c.std = {0.5f, 4.0f};
  return c;
}

TEST(NormalizeVectorsTest, UsesTheStatisticsOfEachInnermostDimension) {
  const io::VectorInputConfig c = ActionConfig();
  // Five stacked 2-d actions (frameskip 5): element i belongs to dimension i % 2.
  const std::vector<float> raw = {1.5f, 2.0f, 0.0f, -2.0f, 3.0f, 6.0f, 1.0f, -10.0f, -1.0f, 0.0f};
  std::vector<float> norm(raw.size());
  NormalizeVectors(c, raw.data(), static_cast<int64_t>(raw.size()), norm.data());
  const std::vector<float> expected = {1.0f, 1.0f, -2.0f, 0.0f, 4.0f, 2.0f, 0.0f, -2.0f, -4.0f, 0.5f};
  for (size_t i = 0; i < raw.size(); ++i) EXPECT_FLOAT_EQ(norm[i], expected[i]) << i;
}

TEST(NormalizeVectorsTest, RoundTripsStackedVectorsInPlace) {
  const io::VectorInputConfig c = ActionConfig();
  Rng rng(1);
  std::vector<float> raw(5 * 2 * 3);  // three steps of frameskip 5
  for (float& v : raw) v = static_cast<float>(rng.Normal() * 3.0);
  std::vector<float> x = raw;
  NormalizeVectors(c, x.data(), static_cast<int64_t>(x.size()), x.data());
  EXPECT_NE(x, raw);
  DenormalizeVectors(c, x.data(), static_cast<int64_t>(x.size()), x.data());
  for (size_t i = 0; i < raw.size(); ++i) EXPECT_NEAR(x[i], raw[i], 1e-5) << i;
}

TEST(DenormalizeVectorsTest, IsTheInverseFormula) {
  const io::VectorInputConfig c = ActionConfig();
  const std::vector<float> norm = {1.0f, 1.0f, -2.0f, 0.5f};
  std::vector<float> raw(norm.size());
  DenormalizeVectors(c, norm.data(), 4, raw.data());
  EXPECT_FLOAT_EQ(raw[0], 1.5f);
  EXPECT_FLOAT_EQ(raw[1], 2.0f);
  EXPECT_FLOAT_EQ(raw[2], 0.0f);
  EXPECT_FLOAT_EQ(raw[3], 0.0f);
}

TEST(EmbedVectorsTest, MatchesNaiveDotProductsWithStridedOutput) {
  Rng rng(2);
  io::LinearWeights w;
  w.out = 10, w.in = 4;
  w.w.resize(40);
  for (float& v : w.w) v = static_cast<float>(rng.Normal());
  const int count = 3, ld = 17;
  std::vector<float> x(count * w.in);
  for (float& v : x) v = static_cast<float>(rng.Normal());
  for (bool bias : {false, true}) {
    w.b.clear();
    if (bias)
      for (int o = 0; o < w.out; ++o) w.b.push_back(static_cast<float>(o) * 0.5f);
    std::vector<float> out(count * ld, -9.0f);
    EmbedVectors(w, x.data(), count, out.data(), ld);
    for (int r = 0; r < count; ++r) {
      for (int o = 0; o < ld; ++o) {
        if (o >= w.out) {
          ASSERT_EQ(out[r * ld + o], -9.0f) << "stride padding written";
          continue;
        }
        double acc = bias ? w.b[o] : 0.0;
        for (int k = 0; k < w.in; ++k) acc += static_cast<double>(w.w[o * w.in + k]) * x[r * w.in + k];
        ASSERT_NEAR(out[r * ld + o], acc, 1e-5) << "row " << r << " out " << o;
      }
    }
  }
}

}  // namespace
}  // namespace sparseplan
