// TrainPredictor: the world model's predictor (and action / proprio encoders) on a feature cache,
// teacher-forced next-frame MSE on the visual + proprio slices, AdamW, as DINO-WM / Sparse Imagination;
// optionally plus a multi-step rollout loss (PredictorTrainOptions::rollout).
//
// Attention modes: kGrouped (randomized grouped attention: per batch a random 1..P/2 patch positions, the
// same in every frame, form a second group; attention stays inside groups and frame-causal; every token
// keeps its loss), kFull (the full-attention baseline: frame-causal only), kCls (the CLS-token baseline:
// the world model over the encoder's single CLS token per frame).
//
// Writes into out_dir: checkpoint.safetensors (resumable, as TrainEncoder), train.log, and the exported
// engine bundle in out_dir/bundle (model.json + weights.safetensors, encoder included).
#ifndef SPARSEPLAN_TRAIN_PREDICTOR_TRAINING_H_
#define SPARSEPLAN_TRAIN_PREDICTOR_TRAINING_H_

#include <torch/torch.h>

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/io/model_config.h"
#include "train/feature_cache.h"
#include "train/param_store.h"
#include "train/training_common.h"

namespace sparseplan::train {

enum class AttentionMode { kGrouped, kFull, kCls };
absl::StatusOr<AttentionMode> ParseAttentionMode(const std::string& name);  // "grouped" | "full" | "cls"
const char* AttentionModeName(AttentionMode mode);

struct PredictorTrainOptions {
  std::string cache_path;      // from BuildFeatureCache; REQUIRED
  std::string encoder_dir;     // the encoder run the cache was made with; REQUIRED
  std::string out_dir;         // REQUIRED
  std::string name = "model";  // the bundle's model name
  AttentionMode mode = AttentionMode::kGrouped;
  io::PredictorConfig predictor;  // depth, heads, dim_head, mlp_width, pos_embedding, num_hist
  int frameskip = 0;              // 0: the dataset's
  float alpha = 1.0f;             // the bundle's objective weight of the proprio term
  // Loss terms per window: 1 is DINO-WM's teacher-forced next-frame loss; R > 1 adds R - 1 steps of the
  // predictor fed its own last prediction (as planning rolls it out), on windows of num_hist + R frames.
  int rollout = 1;
  // > 0: tokens that change between a frame and the next (squared change above 1% of the target's
  // squared norm, the validation report's "changed tokens") weigh 1 + change_weight in the loss, so that
  // the few tokens where the agent and what it pushes move are not drowned by the static background.
  // 0: DINO-WM's plain MSE. The held-out losses stay plain MSE (comparable across runs).
  double change_weight = 0;
  int64_t steps = 3000;
  int batch = 32;
  double lr = 5e-4;
  int64_t warmup = 100;
  double weight_decay = 0.01;
  double dropout = 0.1;
  double val_fraction = 0.1;  // the last episodes, held out (the validation report uses the same split)
  uint64_t seed = 0;
  int64_t checkpoint_every = 500;
  int64_t eval_every = 500;  // held-out loss every this many steps
  bool bf16 = true;
  int64_t stop_after = 0;  // > 0: stop (checkpointed) after this many steps of this invocation
  // A bundle folder of the same architecture (and encoder) whose predictor, action and proprio encoders
  // start this run (continued training: a fresh optimizer and learning-rate schedule), or a predictor
  // run's checkpoint.safetensors (its weights at the step it was saved); "": random init.
  // Ignored when resuming from this run's own checkpoint.
  std::string init_bundle;
};

absl::StatusOr<TrainSummary> TrainPredictor(const PredictorTrainOptions& options);

// The training loss over windows of num_hist + rollout frames: the teacher-forced next-frame MSE of frames
// 0..nh-1 predicting 1..nh (visual + proprio slices), then rollout - 1 steps of the engine's own
// autoregression (core/model/rollout.h, `Rollout` in predictor_model.h): the last predicted frame, its action
// slot set to the action really taken there, replaces the oldest frame of the window, and the predictor's
// next last frame is scored against the real one. Gradients flow through the fed-back predictions, so the
// model learns to correct the drift of its own predictions that planning at horizon H > 1 compounds. The
// result is the mean over the rollout terms (rollout 1: the teacher-forced loss alone).
// `w` holds windows of num_hist + rollout frames (GatherWindows with num_hist + rollout - 1), `allowed`
// the attention mask of num_hist frames (grouped or full), P the predictor's tokens per frame.
// change_weight > 0 weighs each term's changed tokens (PredictorTrainOptions::change_weight); each term is
// then the weighted mean, sum(w * err^2) / (sum(w) * D).
torch::Tensor PredictorLoss(const ParamStore& store, const io::ModelConfig& config, int P,
                            const WindowBatch& w, const torch::Tensor& allowed, double dropout, bool training,
                            int rollout, double change_weight = 0);

// The first held-out episode for a dataset of `episodes` episodes (the split every stage shares).
int64_t FirstValidationEpisode(int64_t episodes, double val_fraction);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_PREDICTOR_TRAINING_H_
