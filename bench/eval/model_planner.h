// ModelPlanner (planner C, what ships): MPC-CEM with the learned predictor and the learned objective,
// through the engine's MpcPlanner, in process. Sparse imagination: a new token subset each MPC step.
#ifndef SPARSEPLAN_BENCH_EVAL_MODEL_PLANNER_H_
#define SPARSEPLAN_BENCH_EVAL_MODEL_PLANNER_H_

#include <map>
#include <memory>
#include <vector>

#include "bench/eval/episode_planner.h"
#include "core/model/rollout.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/plan/mpc.h"

namespace sparseplan::eval {

// Not thread-safe: one per episode worker. `model` and `pool` must outlive it.
class ModelPlanner : public EpisodePlanner {
 public:
  // options.cem.seed is the base seed; StartEpisode derives each episode's seed from it and the episode
  // seed, so results do not depend on which worker ran an episode. alpha < 0: the model's own.
  static absl::StatusOr<std::unique_ptr<ModelPlanner>> Create(const WorldModel& model,
                                                              const MpcOptions& options, float alpha,
                                                              ComputePool& pool);

  std::string kind() const override { return "model"; }
  int history_frames() const override;
  absl::Status StartEpisode(uint64_t episode_seed, const EpisodeGoal& goal) override;
  absl::StatusOr<PlanResult> Plan(std::span<const ObservedFrame* const> history,
                                  std::span<const double> sim_state, std::span<const double> queued) override;

  // The objective's cost between two encoded frames (visual over all T tokens + alpha * proprio), as the
  // planner would score a prediction equal to `a` against goal `b`: used to calibrate the stopping rule.
  absl::StatusOr<double> FrameCost(const ObservedFrame& a, const ObservedFrame& b);

 private:
  ModelPlanner(const WorldModel& model, const MpcOptions& options, float alpha, ComputePool& pool)
      : model_(model), options_(options), alpha_(alpha), pool_(pool) {}

  struct Encoded {
    std::vector<float> visual;     // (T, E)
    std::vector<float> attention;  // (P) CLS attention summed over heads
  };
  absl::StatusOr<Encoded> Encode(const std::vector<uint8_t>& rgb) const;
  absl::StatusOr<const Encoded*> EncodeCached(const ObservedFrame& frame);
  std::vector<float> NormalizedProprio(const std::vector<double>& raw) const;

  const WorldModel& model_;
  MpcOptions options_;
  float alpha_;
  ComputePool& pool_;
  std::unique_ptr<MpcPlanner> mpc_;
  RolloutScratch scratch_;
  Encoded goal_;
  std::vector<float> goal_proprio_;
  std::vector<float> goal_proprio_emb_;  // for the observed cost
  std::map<int64_t, Encoded> cache_;     // frame id -> encoding, the last few frames of this episode
};

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_MODEL_PLANNER_H_
