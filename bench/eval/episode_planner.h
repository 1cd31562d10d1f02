// EpisodePlanner: what the evaluator asks of a planner, whichever imagines the candidates (the learned
// world model that ships, or a diagnostic planner that imagines in copies of the simulator).
//
// The evaluator owns the episode: it resets the simulator, executes the planned actions, and judges
// success. A planner sees the goal's frame and proprio, the observed frames and the actions executed
// between them, never the success signal. Diagnostic planners also read the simulator's state (that is
// what they are for); the shipped planner never does.
#ifndef SPARSEPLAN_BENCH_EVAL_EPISODE_PLANNER_H_
#define SPARSEPLAN_BENCH_EVAL_EPISODE_PLANNER_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace sparseplan::eval {

// One observed frame: taken every frameskip env steps.
struct ObservedFrame {
  int64_t id = 0;                     // running index within the episode (for encoder caches)
  std::vector<uint8_t> rgb;           // (S, S, 3)
  std::vector<double> proprio;        // (Pd) raw
  std::vector<double> actions_after;  // (fs, A) raw actions executed after this frame; empty for the newest
};

struct EpisodeGoal {
  std::vector<uint8_t> rgb;     // the goal state's frame
  std::vector<double> proprio;  // raw
  std::vector<double> state;    // the goal's simulator state: read only by diagnostic planners
};

struct PlanResult {
  std::vector<double> actions;  // (H * fs, A) raw actions of the whole plan, in execution order
  double predicted_cost = 0;    // the plan's cost under the planner's own objective (final CEM mean)
  double observed_cost = -1;    // the objective between the newest observed frame and the goal (what the
                                // stopping rule reads); < 0 when the planner has no learned objective
  double seconds = 0;           // wall time of the planning call
  int kept_tokens = 0;          // tokens imagined per frame (0 for planners without a model)
};

class EpisodePlanner {
 public:
  virtual ~EpisodePlanner() = default;

  // Stable label for reports ("model", "sim-state", "sim-latent").
  virtual std::string kind() const = 0;
  // Frames of history the planner uses (num_hist of the model; 1 for planners that need only the state).
  virtual int history_frames() const = 0;

  // A new episode with this goal. `episode_seed` is the simulator's reset seed: diagnostic planners use it
  // to rebuild per-episode layout (Wall's door) in their simulator copies.
  virtual absl::Status StartEpisode(uint64_t episode_seed, const EpisodeGoal& goal) = 0;

  // Plans from `history` (oldest first, at most history_frames(); every frame but the last has its
  // actions_after). `sim_state` is the simulator's current state, for diagnostic planners only.
  // `queued`: (q, A) raw actions the robot executes from the newest frame on before the plan can reach it
  // (real time; empty in lockstep): the plan holds them as its first q rows (real-time chunking).
  virtual absl::StatusOr<PlanResult> Plan(std::span<const ObservedFrame* const> history,
                                          std::span<const double> sim_state,
                                          std::span<const double> queued) = 0;
};

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_EPISODE_PLANNER_H_
