// The DINO-WM predictor and its action / proprio encoders in libtorch, as functions over a ParamStore with
// the bundle's names (docs/BUNDLE.md "Predictor", "Action and proprio encoders"), plus the rollout and cost
// of the engine (core/model/rollout.h) written the straightforward way, for training, validation and parity.
//
// `P` below is the predictor's tokens per frame: the encoder's patch count, or 1 for a CLS-token model.
#ifndef SPARSEPLAN_TRAIN_PREDICTOR_MODEL_H_
#define SPARSEPLAN_TRAIN_PREDICTOR_MODEL_H_

#include <torch/torch.h>

#include "core/io/model_config.h"
#include "train/param_store.h"

namespace sparseplan::train {

// Adds "predictor.*", "action_encoder.*" and "proprio_encoder.*" for `config` with P tokens per frame.
void InitWorldModelHeads(const io::ModelConfig& config, int P, ParamStore* store);

// Conv1d-with-kernel-1 encoders: x (..., in) -> (..., emb). `name` is "action_encoder" or "proprio_encoder".
torch::Tensor EmbedVector(const ParamStore& store, const std::string& name, const torch::Tensor& x);

// Tokens of frames: visual (B, F, S, E), proprio (B, F, Pd) and step actions (B, F, fs*A), both normalized
// -> (B, F, S, D) = [visual | proprio emb | action emb].
torch::Tensor MakeTokens(const ParamStore& store, const torch::Tensor& visual, const torch::Tensor& proprio,
                         const torch::Tensor& actions);

// The predictor over tokens (B, F * S, D) frame-major, for the kept patch indices `patch_index` (S, int64,
// rows of the positional embedding; ignored by the frame variant) and the allowed-attention mask
// (F * S, F * S). Dropout (DINO-WM: 0.1, after attention's output projection and in the MLP) only when
// `training`. Output frame f predicts frame f + 1.
torch::Tensor PredictorForward(const ParamStore& store, const io::ModelConfig& config, int P,
                               const torch::Tensor& tokens, int frames, const torch::Tensor& patch_index,
                               const torch::Tensor& allowed, double dropout = 0.0, bool training = false);

struct RolloutResult {
  torch::Tensor costs;         // (K)
  torch::Tensor final_tokens;  // (K, S, D), the last predicted frame
};
// The engine's rollout (docs/BUNDLE.md "The computation") for one history and K candidates:
// history_visual (F0, P, E), history_proprio (F0, Pd), history_actions (F0 - 1, fs*A), goal_visual (P, E),
// goal_proprio (Pd), subset (S) int64 kept patches, candidates (K, H, fs*A); all normalized.
RolloutResult Rollout(const ParamStore& store, const io::ModelConfig& config, int P,
                      const torch::Tensor& history_visual, const torch::Tensor& history_proprio,
                      const torch::Tensor& history_actions, const torch::Tensor& goal_visual,
                      const torch::Tensor& goal_proprio, const torch::Tensor& subset,
                      const torch::Tensor& candidates, double alpha);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_PREDICTOR_MODEL_H_
