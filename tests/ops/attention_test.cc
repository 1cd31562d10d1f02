// FrameCausalAttention: matches a naive masked softmax attention (double) for 1..3 frames with and without
// the two-group mask; the mask really isolates earlier frames and other groups; row0_probs is token 0's
// softmax.
#include "core/ops/attention.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

constexpr int kHeads = 2, kDimHead = 4, kInner = kHeads * kDimHead, kS = 5;
constexpr double kTol = 1e-5;
const int32_t kGroups[kS] = {0, 1, 0, 1, 1};

std::vector<float> RandomQkv(int64_t rows, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> v(static_cast<size_t>(rows) * 3 * kInner);
  for (float& x : v) x = static_cast<float>(rng.Uniform() * 4.0 - 2.0);
  return v;
}

bool Allowed(const AttentionSample& s, int64_t query, int64_t key) {
  const int S = s.tokens_per_frame;
  if (key / S > query / S) return false;
  return s.groups == nullptr || s.groups[query % S] == s.groups[key % S];
}

// Softmax probabilities of one query row over all keys of its sample (0 where masked), in double.
std::vector<double> NaiveProbs(const std::vector<float>& qkv, const AttentionSample& s, int head,
                               int64_t query) {
  const int64_t n = static_cast<int64_t>(s.frames) * s.tokens_per_frame;
  const float* q = qkv.data() + (s.row_offset + query) * 3 * kInner + head * kDimHead;
  std::vector<double> p(n, 0.0);
  double mx = -std::numeric_limits<double>::infinity();
  for (int64_t j = 0; j < n; ++j) {
    if (!Allowed(s, query, j)) continue;
    const float* k = qkv.data() + (s.row_offset + j) * 3 * kInner + kInner + head * kDimHead;
    double dot = 0;
    for (int d = 0; d < kDimHead; ++d) dot += static_cast<double>(q[d]) * k[d];
    p[j] = dot / std::sqrt(static_cast<double>(kDimHead));
    mx = std::max(mx, p[j]);
  }
  double sum = 0;
  for (int64_t j = 0; j < n; ++j) {
    p[j] = Allowed(s, query, j) ? std::exp(p[j] - mx) : 0.0;
    sum += p[j];
  }
  for (double& v : p) v /= sum;
  return p;
}

std::vector<double> NaiveAttention(const std::vector<float>& qkv, const std::vector<AttentionSample>& samples,
                                   int64_t rows) {
  std::vector<double> out(static_cast<size_t>(rows) * kInner, 0.0);
  for (const AttentionSample& s : samples) {
    const int64_t n = static_cast<int64_t>(s.frames) * s.tokens_per_frame;
    for (int h = 0; h < kHeads; ++h) {
      for (int64_t i = 0; i < n; ++i) {
        const std::vector<double> p = NaiveProbs(qkv, s, h, i);
        for (int64_t j = 0; j < n; ++j) {
          const float* v = qkv.data() + (s.row_offset + j) * 3 * kInner + 2 * kInner + h * kDimHead;
          for (int d = 0; d < kDimHead; ++d)
            out[(s.row_offset + i) * kInner + h * kDimHead + d] += p[j] * v[d];
        }
      }
    }
  }
  return out;
}

// Samples of 1, 2 and 3 frames packed back to back.
std::vector<AttentionSample> MixedSamples(const int32_t* groups, int64_t* rows) {
  std::vector<AttentionSample> samples;
  int64_t offset = 0;
  for (int frames : {1, 2, 3}) {
    samples.push_back({offset, frames, kS, groups});
    offset += static_cast<int64_t>(frames) * kS;
  }
  *rows = offset;
  return samples;
}

std::vector<float> RunAttention(const std::vector<float>& qkv, const std::vector<AttentionSample>& samples,
                                int64_t rows, int threads = 2, std::vector<float>* row0 = nullptr) {
  ComputePool pool(threads);
  std::vector<float> out(static_cast<size_t>(rows) * kInner, -1.0f);
  FrameCausalAttention(pool, qkv.data(), kHeads, kDimHead, samples, out.data(),
                       row0 ? row0->data() : nullptr);
  return out;
}

class AttentionMaskTest : public testing::TestWithParam<bool> {
 protected:
  const int32_t* groups() const { return GetParam() ? kGroups : nullptr; }
};

TEST_P(AttentionMaskTest, MatchesNaiveReference) {
  int64_t rows = 0;
  const std::vector<AttentionSample> samples = MixedSamples(groups(), &rows);
  const std::vector<float> qkv = RandomQkv(rows, 21);
  const std::vector<double> expected = NaiveAttention(qkv, samples, rows);
  const std::vector<float> out = RunAttention(qkv, samples, rows);
  for (size_t i = 0; i < out.size(); ++i) ASSERT_NEAR(out[i], expected[i], kTol) << "element " << i;
}

TEST_P(AttentionMaskTest, EarlierFramesIgnoreLaterFrames) {
  const std::vector<AttentionSample> samples = {{0, 3, kS, groups()}};
  const int64_t rows = 3 * kS;
  const std::vector<float> qkv = RandomQkv(rows, 22);
  std::vector<float> changed = qkv;
  Rng rng(99);
  for (int64_t r = kS; r < rows; ++r)  // every q, k, v of frames 1 and 2
    for (int c = 0; c < 3 * kInner; ++c)
      changed[r * 3 * kInner + c] += static_cast<float>(rng.Uniform() + 0.5);
  const std::vector<float> a = RunAttention(qkv, samples, rows), b = RunAttention(changed, samples, rows);
  for (int64_t i = 0; i < kS * kInner; ++i) ASSERT_EQ(a[i], b[i]) << "frame-0 element " << i;
  // The change is visible where it may be (frame 2 attends everything), so the check above is not vacuous.
  double diff = 0;
  for (int64_t i = 2 * kS * kInner; i < rows * kInner; ++i) diff += std::abs(a[i] - b[i]);
  EXPECT_GT(diff, 1e-3);
}

TEST_P(AttentionMaskTest, SamplesDoNotInteract) {
  int64_t rows = 0;
  const std::vector<AttentionSample> samples = MixedSamples(groups(), &rows);
  const std::vector<float> qkv = RandomQkv(rows, 23);
  std::vector<float> changed = qkv;
  for (int64_t r = 0; r < samples[1].row_offset; ++r)  // all of sample 0
    for (int c = 0; c < 3 * kInner; ++c) changed[r * 3 * kInner + c] *= -3.0f;
  const std::vector<float> a = RunAttention(qkv, samples, rows), b = RunAttention(changed, samples, rows);
  for (int64_t i = samples[1].row_offset * kInner; i < rows * kInner; ++i) ASSERT_EQ(a[i], b[i]) << i;
}

INSTANTIATE_TEST_SUITE_P(WithAndWithoutGroups, AttentionMaskTest, testing::Bool(),
                         [](const testing::TestParamInfo<bool>& info) {
                           return info.param ? "Groups" : "NoGroups";
                         });

TEST(AttentionTest, GroupZeroIgnoresGroupOneTokens) {
  const std::vector<AttentionSample> samples = {{0, 3, kS, kGroups}};
  const int64_t rows = 3 * kS;
  const std::vector<float> qkv = RandomQkv(rows, 24);
  std::vector<float> changed = qkv;
  for (int64_t r = 0; r < rows; ++r) {
    if (kGroups[r % kS] != 1) continue;
    for (int c = 0; c < 3 * kInner; ++c) changed[r * 3 * kInner + c] = 5.0f - changed[r * 3 * kInner + c];
  }
  const std::vector<float> a = RunAttention(qkv, samples, rows), b = RunAttention(changed, samples, rows);
  double group1_diff = 0;
  for (int64_t r = 0; r < rows; ++r) {
    for (int c = 0; c < kInner; ++c) {
      if (kGroups[r % kS] == 0) {
        ASSERT_EQ(a[r * kInner + c], b[r * kInner + c]) << "group-0 row " << r;
      } else {
        group1_diff += std::abs(a[r * kInner + c] - b[r * kInner + c]);
      }
    }
  }
  EXPECT_GT(group1_diff, 1e-3);
}

TEST(AttentionTest, Row0ProbsAreTokenZerosSoftmax) {
  // row0_probs is (num_samples, heads, frames * S): samples of one shape.
  for (const int32_t* groups : {static_cast<const int32_t*>(nullptr), kGroups}) {
    const int frames = 3;
    const int64_t n = frames * kS;
    std::vector<AttentionSample> samples;
    for (int b = 0; b < 3; ++b) samples.push_back({b * n, frames, kS, groups});
    const int64_t rows = 3 * n;
    const std::vector<float> qkv = RandomQkv(rows, 25);
    std::vector<float> row0(static_cast<size_t>(3 * kHeads * n), -1.0f);
    RunAttention(qkv, samples, rows, 2, &row0);
    for (int b = 0; b < 3; ++b) {
      for (int h = 0; h < kHeads; ++h) {
        const float* p = row0.data() + (b * kHeads + h) * n;
        const std::vector<double> expected = NaiveProbs(qkv, samples[b], h, 0);
        double sum = 0;
        for (int64_t j = 0; j < n; ++j) {
          EXPECT_NEAR(p[j], expected[j], kTol) << "sample " << b << " head " << h << " key " << j;
          sum += p[j];
        }
        EXPECT_NEAR(sum, 1.0, 1e-5) << "sample " << b << " head " << h;
        for (int64_t j = kS; j < n; ++j) EXPECT_EQ(p[j], 0.0f) << "token 0 cannot see later frames";
      }
    }
  }
}

TEST(AttentionTest, BitwiseIdenticalForAnyThreadCount) {
  int64_t rows = 0;
  const std::vector<AttentionSample> samples = MixedSamples(kGroups, &rows);
  const std::vector<float> qkv = RandomQkv(rows, 26);
  const std::vector<float> a = RunAttention(qkv, samples, rows, 1), b = RunAttention(qkv, samples, rows, 3);
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0);
}

TEST(AttentionTest, BitwiseIdenticalForAnyThreadCountAtPredictorSizes) {
  // Rows of 50..170 keys take Eigen's vectorized reductions, whose summation order must not depend on which
  // thread (and so which scratch buffer, at which address) runs a task. Growing sizes make every thread
  // reallocate its scratch between rounds.
  constexpr int kBigHeads = 4, kBigDimHead = 32, kBigInner = kBigHeads * kBigDimHead;
  ComputePool one(1), four(4);
  for (int S = 50; S < 58; ++S) {
    std::vector<AttentionSample> samples;
    for (int b = 0; b < 6; ++b) samples.push_back({int64_t{b} * 3 * S, 3, S, nullptr});
    const int64_t rows = int64_t{6} * 3 * S;
    Rng rng(28 + S);
    std::vector<float> qkv(static_cast<size_t>(rows) * 3 * kBigInner);
    for (float& x : qkv) x = static_cast<float>(rng.Normal());
    auto run = [&](ComputePool& pool) {
      std::vector<float> out(static_cast<size_t>(rows) * kBigInner);
      FrameCausalAttention(pool, qkv.data(), kBigHeads, kBigDimHead, samples, out.data());
      return out;
    };
    const std::vector<float> reference = run(one), out = run(four);
    ASSERT_EQ(std::memcmp(out.data(), reference.data(), out.size() * sizeof(float)), 0) << "S = " << S;
  }
}

TEST(AttentionTest, SingleTokenAttendsOnlyItself) {
  // One token: softmax over one key is 1, so the output is that token's v.
  const std::vector<AttentionSample> samples = {{0, 1, 1, nullptr}};
  const std::vector<float> qkv = RandomQkv(1, 27);
  const std::vector<float> out = RunAttention(qkv, samples, 1);
  for (int c = 0; c < kInner; ++c) EXPECT_FLOAT_EQ(out[c], qkv[2 * kInner + c]);
}

}  // namespace
}  // namespace sparseplan
