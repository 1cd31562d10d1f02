// Validation report: next-frame prediction error of the kept tokens at drop ratios 0 .. 0.9 on held-out
// episodes, the figure the Sparse Imagination paper uses to compare grouped and full attention.
//
// Error = normalized L2: sum over kept tokens of the three predicted frames of ||pred - target||^2 over the
// visual slice, divided by sum ||target||^2 (teacher-forced windows, a new random subset per batch, the
// same subset in every frame, frame-causal attention over the kept tokens only, as at planning time).
// "copy" is the same error for predicting that nothing changes (target = previous frame), a floor any
// useful model must beat.
//
// Open loop (rollout_steps H > 0): from num_hist real frames, the predictor rolls out H frames fed its own
// predictions (the real actions in each action slot), as planning does; the error of the H-th predicted
// frame against the real one, all tokens and changing tokens, against copying the last observed frame.
// Planning scores exactly that frame, so this is the figure a planner's success follows.
#ifndef SPARSEPLAN_TRAIN_VALIDATION_H_
#define SPARSEPLAN_TRAIN_VALIDATION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "train/feature_cache.h"

namespace sparseplan::train {

struct ValidationOptions {
  std::vector<double> drop_ratios = {0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9};
  int64_t windows = 1024;     // held-out windows per ratio (sampled with replacement)
  int batch = 64;             // windows per subset draw
  double val_fraction = 0.1;  // must match training's split
  uint64_t seed = 7;
  int rollout_steps = 5;  // open-loop horizon; 0: teacher-forced errors only
  // Diagnostic: each window is given another window's actions (the batch rolled by one), so the errors
  // show how much the predictor uses its actions (errors equal to the real actions' mean it ignores them).
  bool shuffle_actions = false;
};

struct ValidationRow {
  double drop_ratio = 0;
  int kept = 0;      // tokens kept per frame
  double error = 0;  // normalized L2 (above)
  double copy = 0;   // the nothing-changes baseline's error on the same windows and tokens
  // The same two errors on the tokens that change between frames only (squared change above 1% of the
  // target token's squared norm): the static background dominates the errors above.
  double changed_error = 0;
  double changed_copy = 0;
  double changed_fraction = 0;  // share of kept tokens that change
  // Open loop at rollout_steps (0 when not measured): the H-th predicted frame against the real one, and
  // copying the last observed frame; all kept tokens, then the tokens that change over those H frames.
  double rollout_error = 0;
  double rollout_copy = 0;
  double rollout_changed_error = 0;
  double rollout_changed_copy = 0;
  // The same for the proprio embedding of the H-th frame (the objective's alpha term), normalized likewise.
  double rollout_proprio_error = 0;
  double rollout_proprio_copy = 0;
};

// Evaluates the bundle in `bundle_dir` on `cache` (which must come from the bundle's encoder). CLS-token
// bundles have one token per frame: only drop ratio 0 is reported for them.
absl::StatusOr<std::vector<ValidationRow>> ValidateBundle(const std::string& bundle_dir,
                                                          const FeatureCache& cache,
                                                          const ValidationOptions& options);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_VALIDATION_H_
