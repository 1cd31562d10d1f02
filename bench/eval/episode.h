// RunEpisode: one closed-loop episode of a planner in a simulated env, under one of two clocks:
//   - lockstep: the simulator waits for each plan, then executes all of it (the paper's protocol);
//   - realtime: the robot acts at the env's control rate from an action queue in the SmolVLA async
//     pattern; a plan's measured wall time passes on the robot's clock while it plans, so a slow plan
//     arrives late (its stale rows are dropped) and an empty queue is an underrun (the robot holds still).
// Success is judged here, from the simulator, and never reaches the planner.
#ifndef SPARSEPLAN_BENCH_EVAL_EPISODE_H_
#define SPARSEPLAN_BENCH_EVAL_EPISODE_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "bench/eval/episode_planner.h"
#include "bench/eval/goal_source.h"
#include "bench/eval/stopping_rule.h"
#include "sim/env.h"

namespace sparseplan::eval {

enum class Clock { kLockstep, kRealtime };

struct EpisodeSpec {
  uint64_t reset_seed = 0;  // the simulator's start state (and per-episode layout)
  // Start from the env's reference evaluation start state (Env::SampleStartState, drawn from a seed
  // mixed from reset_seed) where it has one; false: from Reset's state, as the datasets do.
  bool reference_start = true;
  uint64_t goal_seed = 0;  // the goal state
  GoalSpec goal;           // how the goal state is drawn from goal_seed
  int frameskip = 5;       // env steps per observed frame (the model's)
  int max_mpc_steps = 15;  // lockstep budget: planning calls; realtime: the same number of env steps
                           // (max_mpc_steps * horizon * frameskip); both: the episode's env steps when
                           // the stopping rule ends acting early
  int horizon = 5;         // planned steps per chunk (for the realtime budget and queue threshold)
  Clock clock = Clock::kLockstep;
  double queue_threshold = 0.5;  // realtime: observe when queue / chunk <= this (SmolVLA's g)
  bool queued_actions = true;    // realtime: the plan holds the queue's head as its first rows (as the
                                 // robot client's real-time chunking)
  StoppingRule stop;             // the robot's own "arrived" decision
  bool record_frames = false;    // keep every env step's frame (videos, contact sheets)
};

struct EpisodeResult {
  bool reached = false;        // within the success radius after some executed chunk (lockstep) or step
  bool final_success = false;  // within the success radius when the episode ended
  bool stopped = false;        // the stopping rule ended acting before the budget (the rest held idle)
  double initial_distance = 0, final_distance = 0, min_distance = 0;  // env distance units
  std::vector<double> goal_state;            // the episode's goal (the env's state layout)
  int mpc_steps = 0;                         // planning calls
  int64_t env_steps = 0;                     // actions executed (holds included)
  int64_t underruns = 0;                     // realtime: control ticks with an empty queue
  int64_t stale_rows = 0;                    // realtime: planned actions that arrived after their timestep
  std::vector<double> plan_seconds;          // wall time of each planning call
  std::vector<double> predicted_costs;       // the planner's cost of each plan
  std::vector<double> observed_costs;        // the objective of the newest frame at each plan (< 0: none)
  int kept_tokens = 0;                       // of the last plan
  std::vector<std::vector<uint8_t>> frames;  // record_frames: (env_steps + 1) frames
};

// Runs one episode. The env is Reset by it; the planner's StartEpisode is called with the goal.
absl::StatusOr<EpisodeResult> RunEpisode(sim::Env& env, EpisodePlanner& planner, const EpisodeSpec& spec);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_EPISODE_H_
