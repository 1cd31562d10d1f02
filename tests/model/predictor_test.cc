// Predictor: Validate rejects every malformed sample list with a message naming the problem; Forward is
// bitwise independent of the thread count, independent of what else is in the batch (and of chunking), causal
// over frames, honours the group mask, and gathers spatio-temporal positional rows by patch index.
#include "core/model/predictor.h"

#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::HasSubstr;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

std::vector<float> RandomTokens(int64_t rows, int D, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> v(static_cast<size_t>(rows) * D);
  for (float& x : v) x = static_cast<float>(rng.Normal());
  return v;
}

class PredictorTest : public testing::Test {
 protected:
  void SetUp() override { Build(io::SmallConfig()); }

  void Build(const io::ModelConfig& config) {
    bundle_ = io::MakeRandomModelBundle(config, 23);
    auto p = Predictor::Create(bundle_->config, bundle_->weights.predictor);
    ASSERT_TRUE(p.ok()) << p.status();
    predictor_ = std::move(*p);
  }

  int D() const { return predictor_->token_width(); }

  // Runs Forward on a copy of `tokens` and returns the output.
  std::vector<float> Forward(const std::vector<PredictorSample>& samples, std::vector<float> tokens,
                             int threads = 2) const {
    const int64_t rows = static_cast<int64_t>(tokens.size()) / D();
    EXPECT_TRUE(predictor_->Validate(samples, rows).ok()) << predictor_->Validate(samples, rows);
    ComputePool pool(threads);
    PredictorScratch scratch;
    predictor_->Forward(samples, tokens.data(), rows, scratch, pool);
    return tokens;
  }

  std::unique_ptr<io::ModelBundle> bundle_;
  std::unique_ptr<Predictor> predictor_;
};

TEST_F(PredictorTest, Accessors) {
  EXPECT_EQ(predictor_->token_width(), 84);       // E 64 + proprio 10 + action 10
  EXPECT_EQ(predictor_->tokens_per_frame(), 64);  // T = P for a patch-token model
  EXPECT_EQ(predictor_->num_hist(), 3);
  EXPECT_GT(predictor_->SampleFlops(3, 32), predictor_->SampleFlops(2, 32));
}

TEST_F(PredictorTest, ValidateAcceptsAWellFormedBatch) {
  const int32_t a[] = {0, 5, 63}, b[] = {7};
  const std::vector<PredictorSample> samples = {{0, 3, 3, a, nullptr}, {9, 1, 1, b, nullptr}};
  EXPECT_TRUE(predictor_->Validate(samples, 10).ok());
  EXPECT_TRUE(predictor_->Validate({}, 0).ok());
}

TEST_F(PredictorTest, ValidateRejectsMalformedSamples) {
  const int32_t sorted[] = {1, 2, 3}, unsorted[] = {3, 1, 2}, duplicate[] = {2, 2, 3},
                negative[] = {-1, 2, 3}, too_big[] = {1, 2, 64};
  std::vector<int32_t> all(65);
  for (int i = 0; i < 65; ++i) all[i] = i;
  struct Case {
    std::string name;
    std::vector<PredictorSample> samples;
    int64_t rows;
    std::string message;
  } cases[] = {
      {"frames 0", {{0, 0, 3, sorted, nullptr}}, 0, "frames 0 outside 1..3"},
      {"frames > num_hist", {{0, 4, 3, sorted, nullptr}}, 12, "frames 4 outside 1..3"},
      {"S 0", {{0, 1, 0, sorted, nullptr}}, 0, "tokens_per_frame 0 outside 1..64"},
      {"S > P", {{0, 1, 65, all.data(), nullptr}}, 65, "tokens_per_frame 65 outside 1..64"},
      {"no indices", {{0, 1, 3, nullptr, nullptr}}, 3, "no patch indices"},
      {"unsorted", {{0, 1, 3, unsorted, nullptr}}, 3, "strictly increasing in [0, 64)"},
      {"duplicate", {{0, 1, 3, duplicate, nullptr}}, 3, "strictly increasing"},
      {"negative", {{0, 1, 3, negative, nullptr}}, 3, "strictly increasing"},
      {"index >= P", {{0, 1, 3, too_big, nullptr}}, 3, "strictly increasing"},
      {"gap between samples",
       {{0, 1, 3, sorted, nullptr}, {4, 1, 3, sorted, nullptr}},
       7,
       "packed contiguously"},
      {"overlapping samples",
       {{0, 2, 3, sorted, nullptr}, {3, 1, 3, sorted, nullptr}},
       9,
       "packed contiguously"},
      {"first offset not 0", {{1, 1, 3, sorted, nullptr}}, 4, "packed contiguously"},
      {"row count too big", {{0, 2, 3, sorted, nullptr}}, 7, "samples cover 6 rows, buffer has 7"},
      {"row count too small", {{0, 2, 3, sorted, nullptr}}, 5, "samples cover 6 rows, buffer has 5"},
  };
  for (const Case& c : cases) {
    const absl::Status st = predictor_->Validate(c.samples, c.rows);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(Message(st), HasSubstr(c.message)) << c.name;
  }
  // The failing sample is named.
  const std::vector<PredictorSample> second_bad = {{0, 1, 3, sorted, nullptr}, {3, 1, 3, unsorted, nullptr}};
  EXPECT_THAT(Message(predictor_->Validate(second_bad, 6)), HasSubstr("sample 1"));
}

TEST_F(PredictorTest, CreateRejectsWeightsThatDoNotMatchTheConfig) {
  io::PredictorWeights w = bundle_->weights.predictor;
  w.pos_embedding.pop_back();
  auto p = Predictor::Create(bundle_->config, w);
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(p.status()), HasSubstr("predictor.pos_embedding"));
  w = bundle_->weights.predictor;
  w.layers.pop_back();
  EXPECT_THAT(Message(Predictor::Create(bundle_->config, w).status()), HasSubstr("predictor.depth"));
}

TEST_F(PredictorTest, BitwiseIdenticalForAnyThreadCount) {
  // 300 rows per sample span several fixed row blocks of every layer.
  std::vector<int32_t> idx(50);
  for (int i = 0; i < 50; ++i) idx[i] = i + 7;
  const std::vector<PredictorSample> samples = {{0, 3, 50, idx.data(), nullptr},
                                                {150, 3, 50, idx.data(), nullptr}};
  const std::vector<float> in = RandomTokens(300, D(), 1);
  const std::vector<float> a = Forward(samples, in, 1), b = Forward(samples, in, 2);
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0);
  EXPECT_NE(a, in);
}

TEST_F(PredictorTest, SamplesInOneCallEqualSeparateCalls) {
  const int32_t ia[] = {0, 3, 9, 20, 41}, ib[] = {2, 8, 33};
  const std::vector<float> ta = RandomTokens(3 * 5, D(), 2), tb = RandomTokens(2 * 3, D(), 3);
  std::vector<float> both = ta;
  both.insert(both.end(), tb.begin(), tb.end());
  const std::vector<float> joint = Forward({{0, 3, 5, ia, nullptr}, {15, 2, 3, ib, nullptr}}, both);
  const std::vector<float> alone_a = Forward({{0, 3, 5, ia, nullptr}}, ta);
  const std::vector<float> alone_b = Forward({{0, 2, 3, ib, nullptr}}, tb);
  for (size_t k = 0; k < alone_a.size(); ++k) ASSERT_NEAR(joint[k], alone_a[k], 1e-6) << k;
  for (size_t k = 0; k < alone_b.size(); ++k) ASSERT_NEAR(joint[alone_a.size() + k], alone_b[k], 1e-6) << k;
}

TEST_F(PredictorTest, ChunkingDoesNotChangeResults) {
  // 45 samples of 3 x 64 rows exceed kMaxChunkRows (8192), so Forward splits them into chunks.
  std::vector<int32_t> idx(64);
  for (int i = 0; i < 64; ++i) idx[i] = i;
  const int kSamples = 45, rows_per = 3 * 64;
  ASSERT_GT(int64_t{kSamples} * rows_per, Predictor::kMaxChunkRows);
  std::vector<PredictorSample> samples;
  for (int b = 0; b < kSamples; ++b) samples.push_back({int64_t{b} * rows_per, 3, 64, idx.data(), nullptr});
  const std::vector<float> in = RandomTokens(int64_t{kSamples} * rows_per, D(), 4);
  const std::vector<float> out = Forward(samples, in);
  const size_t per = static_cast<size_t>(rows_per) * D();
  for (int b : {0, 41, 42, 44}) {  // both sides of the first chunk boundary (42 * 192 <= 8192 < 43 * 192)
    const std::vector<float> one(in.begin() + b * per, in.begin() + (b + 1) * per);
    const std::vector<float> alone = Forward({{0, 3, 64, idx.data(), nullptr}}, one);
    // A chunk-boundary mistake would be O(1); 1e-6 leaves room for GEMM edge-kernel differences.
    for (size_t k = 0; k < per; ++k) ASSERT_NEAR(out[b * per + k], alone[k], 1e-6) << "sample " << b;
  }
}

TEST_F(PredictorTest, EarlierFramesDoNotSeeLaterFrames) {
  const int32_t idx[] = {4, 10, 11, 30};
  const std::vector<PredictorSample> samples = {{0, 3, 4, idx, nullptr}};
  const std::vector<float> in = RandomTokens(12, D(), 5);
  std::vector<float> changed = in;
  const std::vector<float> noise = RandomTokens(12, D(), 55);
  for (size_t k = 4 * D(); k < changed.size(); ++k) changed[k] += noise[k];  // frames 1 and 2
  const std::vector<float> a = Forward(samples, in), b = Forward(samples, changed);
  for (int k = 0; k < 4 * D(); ++k) ASSERT_EQ(a[k], b[k]) << "frame-0 element " << k;
  double diff = 0;
  for (size_t k = 8 * D(); k < a.size(); ++k) diff += std::abs(a[k] - b[k]);
  EXPECT_GT(diff, 1e-2);
}

TEST_F(PredictorTest, GroupMaskIsolatesGroups) {
  // Single frame with groups {0, 1}: each token attends only itself, so each equals a one-token sample.
  const int32_t idx[] = {6, 20}, groups[] = {0, 1};
  const std::vector<float> in = RandomTokens(2, D(), 6);
  const std::vector<float> grouped = Forward({{0, 1, 2, idx, groups}}, in);
  const std::vector<float> ungrouped = Forward({{0, 1, 2, idx, nullptr}}, in);
  for (int t = 0; t < 2; ++t) {
    const std::vector<float> one(in.begin() + t * D(), in.begin() + (t + 1) * D());
    const std::vector<float> alone = Forward({{0, 1, 1, idx + t, nullptr}}, one);
    for (int k = 0; k < D(); ++k) ASSERT_NEAR(grouped[t * D() + k], alone[k], 1e-5) << "token " << t;
  }
  double diff = 0;
  for (size_t k = 0; k < in.size(); ++k) diff += std::abs(grouped[k] - ungrouped[k]);
  EXPECT_GT(diff, 1e-2);
}

TEST_F(PredictorTest, SpatioTemporalPositionsDependOnThePatchIndex) {
  const int32_t a[] = {3}, b[] = {40};
  const std::vector<float> in = RandomTokens(1, D(), 7);
  const std::vector<float> out_a = Forward({{0, 1, 1, a, nullptr}}, in),
                           out_b = Forward({{0, 1, 1, b, nullptr}}, in);
  double diff = 0;
  for (int k = 0; k < D(); ++k) diff += std::abs(out_a[k] - out_b[k]);
  EXPECT_GT(diff, 1e-2);
}

TEST_F(PredictorTest, FramePositionsIgnoreThePatchIndex) {
  io::ModelConfig c = io::SmallConfig();
  c.predictor.pos_embedding = io::PosEmbedding::kFrame;
  Build(c);
  ASSERT_EQ(bundle_->weights.predictor.pos_embedding.size(), static_cast<size_t>(3 * D()));
  const int32_t a[] = {3, 9}, b[] = {40, 63};
  const std::vector<float> in = RandomTokens(4, D(), 8);
  const std::vector<float> out_a = Forward({{0, 2, 2, a, nullptr}}, in),
                           out_b = Forward({{0, 2, 2, b, nullptr}}, in);
  EXPECT_EQ(out_a, out_b);
  // ... but they do depend on the frame slot: the same token in slot 0 and slot 1 of a 2-frame sample.
  std::vector<float> same(2 * D());
  std::copy(in.begin(), in.begin() + D(), same.begin());
  std::copy(in.begin(), in.begin() + D(), same.begin() + D());
  const int32_t one[] = {5};
  const std::vector<float> out = Forward({{0, 2, 1, one, nullptr}}, same);
  double diff = 0;
  for (int k = 0; k < D(); ++k) diff += std::abs(out[k] - out[D() + k]);
  EXPECT_GT(diff, 1e-2);
}

TEST_F(PredictorTest, OutputRowsAreLayerNormed) {
  // The final LayerNorm: each output row has mean beta-mean and spread set by gamma; with the random
  // near-unit gammas the row mean is close to mean(beta).
  const int32_t idx[] = {1, 2, 3};
  const std::vector<float> out = Forward({{0, 2, 3, idx, nullptr}}, RandomTokens(6, D(), 9));
  const io::NormWeights& n = bundle_->weights.predictor.norm;
  double beta_mean = 0;
  for (float b : n.beta) beta_mean += b;
  beta_mean /= D();
  for (int r = 0; r < 6; ++r) {
    double mean = 0;
    for (int k = 0; k < D(); ++k) mean += out[r * D() + k];
    EXPECT_NEAR(mean / D(), beta_mean, 0.1) << "row " << r;
  }
}

}  // namespace
}  // namespace sparseplan
