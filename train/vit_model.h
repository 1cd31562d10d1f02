// The ViT encoder in libtorch, DINO layout (docs/BUNDLE.md), as functions over a ParamStore with the
// bundle's tensor names: conv patch embedding, CLS token, learned positional embedding, pre-norm blocks
// (LayerScale for dinov2), exact GELU, final LayerNorm. The same layout the engine loads for DINO, so one
// loader serves both. Also the attention and block functions the MAE decoder reuses.
#ifndef SPARSEPLAN_TRAIN_VIT_MODEL_H_
#define SPARSEPLAN_TRAIN_VIT_MODEL_H_

#include <torch/torch.h>

#include <cstdint>
#include <string>

#include "core/io/model_config.h"
#include "train/param_store.h"

namespace sparseplan::train {

// Truncated normal (std, cut at 2 std) from torch's global generator.
torch::Tensor TruncNormal(std::vector<int64_t> shape, double std);

// Multi-head attention of x (B, N, W): qkv = x qkv_w^T (+ qkv_b), rows q|k|v, head h = rows h*dim_head..;
// softmax(q k^T / sqrt(dim_head)) over keys where `allowed` (N, N) is true (undefined: all). -> (B, N,
// inner).
torch::Tensor MultiHeadAttention(const torch::Tensor& x, const torch::Tensor& qkv_w,
                                 const torch::Tensor& qkv_b, int heads, int dim_head,
                                 const torch::Tensor& allowed);

// A DINO pre-norm block under `prefix` ("encoder.blocks.3."). Adds its parameters / runs it.
void InitVitBlock(const std::string& prefix, int width, int mlp_width, bool layer_scale, ParamStore* store);
torch::Tensor VitBlock(const ParamStore& store, const std::string& prefix, const torch::Tensor& x, int heads,
                       double eps, bool layer_scale);

// Adds the "encoder." parameters of `config`, initialized as DINO/MAE do (truncated normal 0.02, zero biases,
// unit norms). The stored pos_embed grid is the config's pos_embed_grid (REQUIRES: == grid()).
void InitEncoder(const io::EncoderConfig& config, ParamStore* store);

// uint8 HWC frames -> (n, 3, image_size, image_size) float, normalized with the config's pixel mean/std
// (x / 255 - mean) / std; resized bilinearly (align_corners false) when `size` != image_size, as the engine.
torch::Tensor FramesToTensor(const uint8_t* const* frames, int64_t n, int size,
                             const io::EncoderConfig& config);

struct EncodedFrames {
  torch::Tensor patches;  // (B, P or kept, E) after the final norm
  torch::Tensor cls;      // (B, E) after the final norm
};
// Encodes preprocessed images (B, 3, S, S). With `keep` (B, K) int64 patch indices, only those patches
// (plus CLS) enter the blocks, with their positional embeddings (the MAE encoder pass).
EncodedFrames EncodeImages(const ParamStore& store, const io::EncoderConfig& config,
                           const torch::Tensor& images, const torch::Tensor& keep = {});

// (B, 3, S, S) -> (B, P, p * p * 3), patches in raster order, pixels (row, col, channel) inside a patch.
torch::Tensor Patchify(const torch::Tensor& images, int patch);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_VIT_MODEL_H_
