// AdamW with decoupled weight decay (Loshchilov & Hutter), written out so that its whole state is plain
// tensors a checkpoint can hold, and a warmup + cosine learning-rate schedule.
#ifndef SPARSEPLAN_TRAIN_ADAMW_H_
#define SPARSEPLAN_TRAIN_ADAMW_H_

#include <torch/torch.h>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "train/param_store.h"

namespace sparseplan::train {

struct AdamWOptions {
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  double weight_decay =
      0.01;  // applied to matrices only (dim >= 2), not to biases, norms or embeddings' rows
};

class AdamW {
 public:
  // Optimizes the parameters of `store` whose names start with `prefix` (a prefix list joined by '|').
  AdamW(const ParamStore& store, const std::vector<std::string>& prefixes, AdamWOptions options);

  // One update with learning rate `lr` from the current .grad() of each parameter (missing grads skip).
  void Step(double lr);
  void ZeroGrad();
  int64_t steps() const { return steps_; }

  // The state as name -> tensor ("adam_m/<param>", "adam_v/<param>"), and back.
  void AppendState(std::vector<std::pair<std::string, torch::Tensor>>* out) const;
  absl::Status LoadState(const std::map<std::string, torch::Tensor>& tensors, int64_t steps);

 private:
  std::vector<std::string> names_;
  std::vector<torch::Tensor> params_, m_, v_;
  std::vector<bool> decay_;
  AdamWOptions options_;
  int64_t steps_ = 0;
};

// Linear warmup over `warmup` steps to `peak`, then cosine decay to `peak * final_fraction` at `total`.
double WarmupCosine(int64_t step, int64_t total, int64_t warmup, double peak, double final_fraction = 0.1);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_ADAMW_H_
