#include "core/model/predictor.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/ops/attention.h"
#include "core/ops/linear.h"
#include "core/ops/norm.h"

namespace sparseplan {

absl::StatusOr<std::unique_ptr<Predictor>> Predictor::Create(const io::ModelConfig& config,
                                                             const io::PredictorWeights& weights) {
  const int D = config.token_width(), T = config.predictor_tokens();
  const size_t pe_rows = static_cast<size_t>(config.pos_embedding_rows());
  if (weights.pos_embedding.size() != pe_rows * D) {
    return absl::InvalidArgumentError(
        absl::StrCat("predictor.pos_embedding: ", weights.pos_embedding.size(), " values, the config needs ",
                     pe_rows, " rows x ", D, " (predictor.visual_tokens '",
                     io::VisualTokensName(config.predictor.visual_tokens), "')"));
  }
  if (weights.layers.size() != static_cast<size_t>(config.predictor.depth)) {
    return absl::InvalidArgumentError("predictor: layer count does not match predictor.depth");
  }
  return std::unique_ptr<Predictor>(new Predictor(config.predictor, weights, D, T));
}

absl::Status Predictor::Validate(std::span<const PredictorSample> samples, int64_t rows) const {
  int64_t expected_offset = 0;
  for (size_t b = 0; b < samples.size(); ++b) {
    const PredictorSample& s = samples[b];
    const std::string where = absl::StrCat("sample ", b, ": ");
    if (s.frames < 1 || s.frames > config_.num_hist) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, "frames ", s.frames, " outside 1..", config_.num_hist));
    }
    if (s.tokens_per_frame < 1 || s.tokens_per_frame > T_) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, "tokens_per_frame ", s.tokens_per_frame, " outside 1..", T_));
    }
    if (s.patch_indices == nullptr) return absl::InvalidArgumentError(where + "no patch indices");
    for (int i = 0; i < s.tokens_per_frame; ++i) {
      const int32_t idx = s.patch_indices[i];
      if (idx < 0 || idx >= T_ || (i > 0 && idx <= s.patch_indices[i - 1])) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, "patch indices must be strictly increasing in [0, ", T_, ")"));
      }
    }
    if (s.row_offset != expected_offset) {
      return absl::InvalidArgumentError(where + "samples must be packed contiguously in order");
    }
    expected_offset += static_cast<int64_t>(s.frames) * s.tokens_per_frame;
  }
  if (expected_offset != rows) {
    return absl::InvalidArgumentError(
        absl::StrCat("samples cover ", expected_offset, " rows, buffer has ", rows));
  }
  return absl::OkStatus();
}

double Predictor::SampleFlops(int frames, int tokens_per_frame) const {
  const double n = static_cast<double>(frames) * tokens_per_frame;
  const double D = D_, inner = config_.inner(), mlp = config_.mlp_width;
  const double linear = 2.0 * n * (D * 3 * inner + inner * D + 2 * D * mlp);
  // Frame f's queries see (f + 1) * S keys: QK^T and PV each cost 2 * S * keys * inner.
  double attention = 0;
  for (int f = 0; f < frames; ++f)
    attention += 2.0 * 2.0 * tokens_per_frame * (f + 1.0) * tokens_per_frame * inner;
  return config_.depth * (linear + attention);
}

void Predictor::Forward(std::span<const PredictorSample> samples, float* tokens, int64_t rows,
                        PredictorScratch& scratch, ComputePool& pool, StageTimes* times) const {
  (void)rows;
  // Samples never interact, so chunks of whole samples bound memory without changing any result.
  size_t begin = 0;
  while (begin < samples.size()) {
    size_t end = begin;
    int64_t chunk_rows = 0;
    while (end < samples.size()) {
      const int64_t r = static_cast<int64_t>(samples[end].frames) * samples[end].tokens_per_frame;
      if (end > begin && chunk_rows + r > kMaxChunkRows) break;
      chunk_rows += r;
      ++end;
    }
    std::vector<PredictorSample> chunk(samples.begin() + begin, samples.begin() + end);
    const int64_t base = chunk.front().row_offset;
    for (PredictorSample& s : chunk) s.row_offset -= base;
    ForwardChunk(chunk, tokens + base * D_, chunk_rows, scratch, pool, times);
    begin = end;
  }
}

void Predictor::ForwardChunk(std::span<const PredictorSample> samples, float* x, int64_t rows,
                             PredictorScratch& scratch, ComputePool& pool, StageTimes* times) const {
  const int D = D_, inner = config_.inner(), mlp_width = config_.mlp_width;
  const float eps = config_.layer_norm_eps;
  scratch.h.resize(static_cast<size_t>(rows) * D);
  scratch.qkv.resize(static_cast<size_t>(rows) * 3 * inner);
  scratch.attn.resize(static_cast<size_t>(rows) * inner);
  scratch.mlp.resize(static_cast<size_t>(rows) * mlp_width);

  {
    // Positional embedding: spatio-temporal rows are gathered for the kept tokens (f * T + index);
    // the frame variant adds slot f's row to every token of frame f.
    ScopedStageTimer t(SPARSEPLAN_STAGE(times, norm_other));
    const float* pe = weights_.pos_embedding.data();
    const bool spatial = config_.pos_embedding == io::PosEmbedding::kSpatioTemporal;
    for (const PredictorSample& s : samples) {
      for (int f = 0; f < s.frames; ++f) {
        for (int i = 0; i < s.tokens_per_frame; ++i) {
          const int64_t pe_row = spatial ? static_cast<int64_t>(f) * T_ + s.patch_indices[i] : f;
          float* row = x + (s.row_offset + static_cast<int64_t>(f) * s.tokens_per_frame + i) * D;
          const float* e = pe + pe_row * D;
          for (int k = 0; k < D; ++k) row[k] += e[k];
        }
      }
    }
  }

  std::vector<AttentionSample> attn_samples(samples.size());
  for (size_t b = 0; b < samples.size(); ++b) {
    attn_samples[b] = {samples[b].row_offset, samples[b].frames, samples[b].tokens_per_frame,
                       samples[b].groups};
  }

  for (const io::PredictorLayerWeights& w : weights_.layers) {
    {
      ScopedStageTimer t(SPARSEPLAN_STAGE(times, norm_other));
      LayerNorm(pool, x, rows, D, w.attn_norm, eps, scratch.h.data());
    }
    {
      ScopedStageTimer t(SPARSEPLAN_STAGE(times, qkv));
      Linear(pool, scratch.h.data(), rows, D, w.to_qkv, scratch.qkv.data(), 3 * inner);
    }
    {
      ScopedStageTimer t(SPARSEPLAN_STAGE(times, attention));
      FrameCausalAttention(pool, scratch.qkv.data(), config_.heads, config_.dim_head, attn_samples,
                           scratch.attn.data());
    }
    {
      ScopedStageTimer t(SPARSEPLAN_STAGE(times, out_proj));
      Linear(pool, scratch.attn.data(), rows, inner, w.to_out, x, D, Epilogue::kAccumulate);
    }
    {
      ScopedStageTimer t(SPARSEPLAN_STAGE(times, norm_other));
      LayerNorm(pool, x, rows, D, w.mlp_norm, eps, scratch.h.data());
    }
    {
      ScopedStageTimer t(SPARSEPLAN_STAGE(times, mlp));
      Linear(pool, scratch.h.data(), rows, D, w.fc1, scratch.mlp.data(), mlp_width, Epilogue::kGelu);
      Linear(pool, scratch.mlp.data(), rows, mlp_width, w.fc2, x, D, Epilogue::kAccumulate);
    }
  }
  ScopedStageTimer t(SPARSEPLAN_STAGE(times, norm_other));
  LayerNorm(pool, x, rows, D, weights_.norm, eps, x);
}

}  // namespace sparseplan
