// SimPlanner: the diagnostic planners. They run the same MPC-CEM as the shipped planner, but imagine each
// candidate in a copy of the simulator instead of the learned predictor:
//   - "sim-state"  (planner A): scored by the env's own distance to the goal state: the ceiling of
//                  CEM/MPC at this horizon on these start/goal pairs;
//   - "sim-latent" (planner B): the candidate's final frame is rendered, encoded by the model's encoder
//                  and scored by the model's own objective on the same token subset a sparse planner would
//                  keep: is the latent cost the problem?
// Evaluation only: never linked into server/. They read the simulator's state (their purpose) but never
// its success signal.
#ifndef SPARSEPLAN_BENCH_EVAL_SIM_PLANNER_H_
#define SPARSEPLAN_BENCH_EVAL_SIM_PLANNER_H_

#include <memory>
#include <string>
#include <vector>

#include "bench/eval/episode_planner.h"
#include "core/imagine/selectors.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/plan/cem.h"
#include "sim/env.h"

namespace sparseplan::eval {

enum class SimCost { kState, kLatent };

struct SimPlannerOptions {
  SimCost cost = SimCost::kState;
  CemOptions cem;           // cem.seed is the base seed (mixed with each episode's seed)
  float drop_ratio = 0.0f;  // kLatent: fraction of tokens the cost ignores, a new random subset per step
  float alpha = -1.0f;      // kLatent: proprio weight; < 0: the model's
};

// Not thread-safe: one per episode worker. `model` (action normalization; encoder and objective for
// kLatent) and `pool` must outlive it. `sim_copy` is the planner's own simulator instance of the
// evaluated env, created with the same EnvOptions.
class SimPlanner : public EpisodePlanner {
 public:
  SimPlanner(const WorldModel& model, std::unique_ptr<sim::Env> sim_copy, const SimPlannerOptions& options,
             ComputePool& pool);

  std::string kind() const override { return options_.cost == SimCost::kState ? "sim-state" : "sim-latent"; }
  int history_frames() const override { return 1; }
  absl::Status StartEpisode(uint64_t episode_seed, const EpisodeGoal& goal) override;
  absl::StatusOr<PlanResult> Plan(std::span<const ObservedFrame* const> history,
                                  std::span<const double> sim_state, std::span<const double> queued) override;

 private:
  // Costs (N) of the CEM's current candidates (N, H, fs*A) normalized.
  // The predictor-facing visual tokens (T, E) of one rendered frame.
  absl::StatusOr<std::vector<float>> EncodeOne(const std::vector<uint8_t>& rgb);
  absl::Status Score(const std::vector<float>& candidates, std::span<const double> sim_state,
                     const std::vector<int32_t>& subset, std::vector<float>* costs);

  const WorldModel& model_;
  std::unique_ptr<sim::Env> sim_;
  SimPlannerOptions options_;
  ComputePool& pool_;
  EpisodeGoal goal_;
  std::vector<float> goal_visual_;  // (T, E)
  std::vector<float> goal_proprio_emb_;
  uint64_t episode_seed_ = 0;
  uint64_t step_count_ = 0;
  std::unique_ptr<TokenSelector> selector_;
};

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_SIM_PLANNER_H_
