// Pieces shared by the encoder and predictor training loops: option checks, seeding, bf16 autocast,
// checkpoints.
#ifndef SPARSEPLAN_TRAIN_TRAINING_COMMON_H_
#define SPARSEPLAN_TRAIN_TRAINING_COMMON_H_

#include <torch/torch.h>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "train/adamw.h"
#include "train/param_store.h"

namespace sparseplan::train {

// Runs torch's intra-op work on `threads` threads, and the BLAS under it too when that is OpenBLAS, whose own
// pool would otherwise keep one thread per core spinning in every matrix product (two runs on two cores
// then stall each other). Call before any training work; `threads` > 0.
void SetComputeThreads(int threads);

// Seeds torch's global generator and returns a 64-bit stream for step `step` of a run with `seed`.
uint64_t SeedStep(uint64_t seed, int64_t step);

// Enables CPU autocast to bfloat16 for its lifetime (no-op when `enabled` is false).
class Bf16Autocast {
 public:
  explicit Bf16Autocast(bool enabled);
  ~Bf16Autocast();

 private:
  bool enabled_;
};

// checkpoint.safetensors: parameters ("param/<name>"), optimizer state, metadata step + `extra`.
absl::Status SaveCheckpoint(const std::string& path, const ParamStore& store, const AdamW& optimizer,
                            int64_t step, const std::map<std::string, std::string>& extra);
// The parameters among a checkpoint's tensors: its "param/<name>" entries, keyed by <name>.
std::map<std::string, torch::Tensor> CheckpointParams(const std::map<std::string, torch::Tensor>& tensors);
// Loads a checkpoint into store + optimizer when `path` exists; *step = 0 when there is none. A checkpoint
// whose "config" metadata differs from `config_text` is refused (FailedPrecondition), so a changed command
// line never resumes into a different model.
absl::Status MaybeResume(const std::string& path, const std::string& config_text, ParamStore* store,
                         AdamW* optimizer, int64_t* step);

// What a training run did: mean losses of its first and last tenth of steps (this invocation's steps), the
// held-out losses at the first and last evaluation (predictor only), and the time it took.
struct TrainSummary {
  int64_t start_step = 0, end_step = 0;
  double first_loss = 0, last_loss = 0;
  double held_out_first = -1, held_out_last = -1;
  double seconds = 0;
};

// Accumulates per-step losses into a TrainSummary.
class LossTrack {
 public:
  LossTrack(int64_t start_step, int64_t end_step) : start_(start_step), end_(end_step) {}
  void Add(int64_t step, double loss);
  void Fill(TrainSummary* summary) const;

 private:
  int64_t start_, end_;
  std::vector<double> losses_;
};

// "" when the options are fine, otherwise the message.
std::string CheckPositive(const char* name, double value);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_TRAINING_COMMON_H_
