#include "core/model/vit_encoder.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/ops/attention.h"
#include "core/ops/interpolate.h"
#include "core/ops/linear.h"
#include "core/ops/norm.h"

namespace sparseplan {

absl::StatusOr<std::unique_ptr<VitEncoder>> VitEncoder::Create(const io::EncoderConfig& config,
                                                               const io::EncoderWeights& weights) {
  const int E = config.width, G = config.grid(), g = config.pos_embed_grid;
  if (weights.pos_embed.size() != static_cast<size_t>(1 + g * g) * E) {
    return absl::InvalidArgumentError("encoder.pos_embed: size does not match pos_embed_grid");
  }
  auto enc = std::unique_ptr<VitEncoder>(new VitEncoder(config, weights));
  if (g == G) {
    enc->pos_embed_ = weights.pos_embed;
    return enc;
  }
  enc->pos_embed_.resize(static_cast<size_t>(1 + G * G) * E);
  std::copy_n(weights.pos_embed.begin(), E, enc->pos_embed_.begin());  // the CLS row is not resampled
  const double inv_scale = config.interpolate_offset > 0
                               ? g / (G + static_cast<double>(config.interpolate_offset))
                               : static_cast<double>(g) / G;
  BicubicResizeHWC(weights.pos_embed.data() + E, g, g, E, enc->pos_embed_.data() + E, G, G, inv_scale,
                   inv_scale);
  return enc;
}

absl::Status VitEncoder::Encode(std::span<const ImageView> frames, ComputePool& pool, EncoderOutput* out,
                                StageTimes* times) const {
  ScopedStageTimer timer(SPARSEPLAN_STAGE(times, encoder));
  const int S = config_.image_size;
  const size_t image_floats = static_cast<size_t>(3) * S * S;
  std::vector<float> images(frames.size() * image_floats);
  for (size_t i = 0; i < frames.size(); ++i) {
    absl::Status st = PreprocessFrame(config_, frames[i], images.data() + i * image_floats);
    if (!st.ok()) return absl::InvalidArgumentError(absl::StrCat("frames[", i, "]: ", st.message()));
  }
  EncodePreprocessed(images.data(), static_cast<int>(frames.size()), pool, out);
  return absl::OkStatus();
}

namespace {

// The encoder's intermediate buffers, kept per calling thread between calls: allocating them fresh
// (zero-filled, and for a batch of frames mmap-ed and page-faulted) took more time than the 1-frame
// encode's arithmetic. Every buffer is fully written before it is read, so none is cleared.
struct EncoderScratch {
  std::vector<float> cols, x, patches, h, qkv, attn, tmp, mlp, row0;
  size_t bytes() const {
    size_t n = 0;
    for (const auto* v : {&cols, &x, &patches, &h, &qkv, &attn, &tmp, &mlp, &row0}) n += v->capacity();
    return n * sizeof(float);
  }
  // Buffers above this stay only for the call that needed them: many request threads each holding a
  // large batch's buffers would pin memory for nothing.
  static constexpr size_t kKeepBytes = 8 << 20;
};

float* Sized(std::vector<float>& v, size_t n) {
  if (v.size() < n) v.resize(n);
  return v.data();
}

}  // namespace

void VitEncoder::EncodePreprocessed(const float* images, int n, ComputePool& pool, EncoderOutput* out) const {
  const int E = config_.width, p = config_.patch_size, G = config_.grid(), P = G * G, S = config_.image_size;
  const int T = P + 1;  // tokens per frame, CLS first
  const int64_t rows = static_cast<int64_t>(n) * T;
  const float eps = config_.layer_norm_eps;

  // Patch embedding as a GEMM over im2col rows (c, ky, kx): the conv's weight layout flattened.
  const int patch_len = 3 * p * p;
  thread_local EncoderScratch scratch;
  float* const cols = Sized(scratch.cols, static_cast<size_t>(n) * P * patch_len);  // (N*P, 3*p*p)
  for (int i = 0; i < n; ++i) {
    const float* img = images + static_cast<size_t>(i) * 3 * S * S;
    for (int gy = 0; gy < G; ++gy) {
      for (int gx = 0; gx < G; ++gx) {
        float* col = cols + (static_cast<size_t>(i) * P + gy * G + gx) * patch_len;
        for (int c = 0; c < 3; ++c) {
          for (int ky = 0; ky < p; ++ky) {
            const float* src = img + (static_cast<size_t>(c) * S + gy * p + ky) * S + gx * p;
            std::copy_n(src, p, col + (c * p + ky) * p);
          }
        }
      }
    }
  }
  const size_t x_size = static_cast<size_t>(rows) * E;
  float* const x = Sized(scratch.x, x_size);  // (N*T, E)
  float* const patches = Sized(scratch.patches, static_cast<size_t>(n) * P * E);
  Linear(pool, cols, static_cast<int64_t>(n) * P, patch_len, weights_.patch_embed, patches, E);
  for (int i = 0; i < n; ++i) {
    float* xi = x + static_cast<size_t>(i) * T * E;
    std::copy_n(weights_.cls_token.data(), E, xi);
    std::copy_n(patches + static_cast<size_t>(i) * P * E, static_cast<size_t>(P) * E, xi + E);
    for (int64_t k = 0; k < static_cast<int64_t>(T) * E; ++k) xi[k] += pos_embed_[k];
  }

  std::vector<AttentionSample> samples(n);
  for (int i = 0; i < n; ++i) samples[i] = {static_cast<int64_t>(i) * T, 1, T, nullptr};
  float* const h = Sized(scratch.h, x_size);
  float* const qkv = Sized(scratch.qkv, static_cast<size_t>(rows) * 3 * E);
  float* const attn = Sized(scratch.attn, x_size);
  float* const tmp = Sized(scratch.tmp, x_size);
  float* const mlp = Sized(scratch.mlp, static_cast<size_t>(rows) * config_.mlp_width);
  float* const row0 = Sized(scratch.row0, static_cast<size_t>(n) * config_.heads * T);
  const bool layer_scale = config_.variant == io::EncoderVariant::kDinoV2;
  for (size_t b = 0; b < weights_.blocks.size(); ++b) {
    const io::EncoderBlockWeights& w = weights_.blocks[b];
    const bool last = b + 1 == weights_.blocks.size();
    LayerNorm(pool, x, rows, E, w.norm1, eps, h);
    Linear(pool, h, rows, E, w.qkv, qkv, 3 * E);
    FrameCausalAttention(pool, qkv, config_.heads, E / config_.heads, samples, attn, last ? row0 : nullptr);
    if (layer_scale) {
      Linear(pool, attn, rows, E, w.proj, tmp, E);
      for (int64_t r = 0; r < rows; ++r)
        for (int k = 0; k < E; ++k) x[r * E + k] += w.ls1[k] * tmp[r * E + k];
    } else {
      Linear(pool, attn, rows, E, w.proj, x, E, Epilogue::kAccumulate);
    }
    LayerNorm(pool, x, rows, E, w.norm2, eps, h);
    Linear(pool, h, rows, E, w.fc1, mlp, config_.mlp_width, Epilogue::kGelu);
    if (layer_scale) {
      Linear(pool, mlp, rows, config_.mlp_width, w.fc2, tmp, E);
      for (int64_t r = 0; r < rows; ++r)
        for (int k = 0; k < E; ++k) x[r * E + k] += w.ls2[k] * tmp[r * E + k];
    } else {
      Linear(pool, mlp, rows, config_.mlp_width, w.fc2, x, E, Epilogue::kAccumulate);
    }
  }
  LayerNorm(pool, x, rows, E, weights_.norm, eps, x);

  out->num_frames = n;
  out->patch_tokens.resize(static_cast<size_t>(n) * P * E);
  out->cls.resize(static_cast<size_t>(n) * E);
  out->cls_attention.resize(static_cast<size_t>(n) * config_.heads * P);
  for (int i = 0; i < n; ++i) {
    const float* xi = x + static_cast<size_t>(i) * T * E;
    std::copy_n(xi, E, out->cls.data() + static_cast<size_t>(i) * E);
    std::copy_n(xi + E, static_cast<size_t>(P) * E,
                out->patch_tokens.data() + static_cast<size_t>(i) * P * E);
    for (int hd = 0; hd < config_.heads; ++hd) {
      const float* src = row0 + (static_cast<size_t>(i) * config_.heads + hd) * T + 1;  // skip CLS key
      std::copy_n(src, P, out->cls_attention.data() + (static_cast<size_t>(i) * config_.heads + hd) * P);
    }
  }
  if (scratch.bytes() > EncoderScratch::kKeepBytes) scratch = EncoderScratch();
}

}  // namespace sparseplan
