#include "core/ops/attention.h"

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <vector>

namespace sparseplan {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using ConstStrided = Eigen::Map<const RowMatrix, 0, Eigen::OuterStride<>>;
using Strided = Eigen::Map<RowMatrix, 0, Eigen::OuterStride<>>;

// Score rows are padded to whole vector packets and start aligned, so the softmax below runs on full
// packets only: with rows of F * S floats at arbitrary offsets Eigen would fall back to scalar expf for
// each row's unaligned head and its tail (measured: most of the encoder's softmax time).
constexpr int64_t kScorePad = EIGEN_MAX_ALIGN_BYTES / sizeof(float);
using ScoreMap = Eigen::Map<RowMatrix, Eigen::AlignedMax, Eigen::OuterStride<>>;

int64_t PaddedKeys(int64_t keys) { return (keys + kScorePad - 1) / kScorePad * kScorePad; }

// Softmax of each of `rows` rows (`keys` valid values, `ld` floats apart, ld a multiple of kScorePad)
// in place; the padding of each row is set to -inf first, so it takes no probability.
void SoftmaxRows(float* scores, int64_t rows, int64_t keys, int64_t ld) {
  for (int64_t r = 0; r < rows; ++r) {
    float* row_data = scores + r * ld;
    for (int64_t j = keys; j < ld; ++j) row_data[j] = -std::numeric_limits<float>::infinity();
    Eigen::Map<Eigen::ArrayXf, Eigen::AlignedMax> row(row_data, ld);
    const float mx = row.maxCoeff();
    row = (row - mx).exp();
    row /= row.sum();
  }
}

// score_buffer: S x PaddedKeys(F * S) floats, aligned to EIGEN_MAX_ALIGN_BYTES.
void AttendOneHead(const float* qkv, int64_t ld_qkv, int inner, int head, int dim_head,
                   const AttentionSample& s, float* out, int64_t ld_out, float* row0_probs,
                   float* score_buffer) {
  const int S = s.tokens_per_frame;
  const float scale = 1.0f / std::sqrt(static_cast<float>(dim_head));
  const float* base = qkv + s.row_offset * ld_qkv + static_cast<int64_t>(head) * dim_head;
  for (int f = 0; f < s.frames; ++f) {
    const int64_t keys = static_cast<int64_t>(f + 1) * S;
    const float* q = base + static_cast<int64_t>(f) * S * ld_qkv;
    const int64_t ld = PaddedKeys(keys);
    ScoreMap scores(score_buffer, S, keys, Eigen::OuterStride<>(ld));
    ConstStrided Q(q, S, dim_head, Eigen::OuterStride<>(ld_qkv));
    ConstStrided K(base + inner, keys, dim_head, Eigen::OuterStride<>(ld_qkv));
    scores.noalias() = (Q * scale) * K.transpose();
    if (s.groups != nullptr) {
      constexpr float kNegInf = -std::numeric_limits<float>::infinity();
      for (int i = 0; i < S; ++i) {
        for (int64_t j = 0; j < keys; ++j) {
          if (s.groups[i] != s.groups[j % S]) scores(i, j) = kNegInf;
        }
      }
    }
    SoftmaxRows(score_buffer, S, keys, ld);
    if (f == 0 && row0_probs != nullptr) {
      // Only frame 0 holds token 0; later frames' keys are masked for it, so zeros fill the rest.
      const int64_t n = static_cast<int64_t>(s.frames) * S;
      for (int64_t j = 0; j < n; ++j) row0_probs[j] = j < keys ? scores(0, j) : 0.0f;
    }
    float* o =
        out + (s.row_offset + static_cast<int64_t>(f) * S) * ld_out + static_cast<int64_t>(head) * dim_head;
    const float* v = base + 2 * inner;
    ConstStrided V(v, keys, dim_head, Eigen::OuterStride<>(ld_qkv));
    Strided O(o, S, dim_head, Eigen::OuterStride<>(ld_out));
    O.noalias() = scores * V;
  }
}

}  // namespace

void FrameCausalAttention(ComputePool& pool, const float* qkv, int heads, int dim_head,
                          std::span<const AttentionSample> samples, float* out, float* row0_probs) {
  const int inner = heads * dim_head;
  const int64_t ld_qkv = 3 * static_cast<int64_t>(inner);
  const int64_t num_tasks = static_cast<int64_t>(samples.size()) * heads;
  pool.ParallelFor(num_tasks, [&](int64_t task) {
    const int64_t b = task / heads;
    const int h = static_cast<int>(task % heads);
    const AttentionSample& s = samples[b];
    // Reused scratch, one per thread, grown to the largest (S, F*S) block seen: reallocating per frame
    // would page-fault a fresh mapping for every (sample, head, frame).
    // Aligned, because Eigen's vectorized row sums split by alignment: an unaligned buffer would make the
    // summation order (and the last bits) depend on which thread ran the task.
    thread_local std::vector<float, Eigen::aligned_allocator<float>> scores;
    const size_t need =
        static_cast<size_t>(s.tokens_per_frame) * PaddedKeys(int64_t{s.frames} * s.tokens_per_frame);
    if (scores.size() < need) scores.resize(need);
    float* probs = nullptr;
    if (row0_probs != nullptr) {
      const int64_t n = static_cast<int64_t>(s.frames) * s.tokens_per_frame;
      probs = row0_probs + (b * heads + h) * n;
    }
    AttendOneHead(qkv, ld_qkv, inner, h, dim_head, s, out, inner, probs, scores.data());
  });
}

}  // namespace sparseplan
