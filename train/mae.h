// Masked-autoencoder pre-training of the encoder (He et al., 2022): a random 75% of the patches is hidden,
// the encoder sees the rest (with CLS), a small decoder reconstructs the hidden patches' pixels, and the
// loss is their MSE. Only the encoder ("encoder.*") is kept; the decoder ("mae.*") is discarded.
#ifndef SPARSEPLAN_TRAIN_MAE_H_
#define SPARSEPLAN_TRAIN_MAE_H_

#include <torch/torch.h>

#include "core/io/model_config.h"
#include "train/param_store.h"

namespace sparseplan::train {

struct MaeOptions {
  int decoder_width = 64;
  int decoder_depth = 2;
  int decoder_heads = 4;
  int decoder_mlp = 128;
  double mask_ratio = 0.75;  // fraction of patches hidden from the encoder
};

// Adds the "mae." decoder parameters.
void InitMaeDecoder(const io::EncoderConfig& encoder, const MaeOptions& options, ParamStore* store);

// Reconstruction MSE over the hidden patches of preprocessed images (B, 3, S, S); the masks are drawn
// from torch's global generator.
torch::Tensor MaeLoss(const ParamStore& store, const io::EncoderConfig& encoder, const MaeOptions& options,
                      const torch::Tensor& images);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_MAE_H_
