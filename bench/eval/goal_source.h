// Where an evaluation episode's goal comes from: a random state of the env (PointMaze, Wall: the reference
// code's random_state goals) or the end of a trajectory segment of the env's dataset policy from the
// episode's start state (PushT, Block Pushing: the reference code's goals from dataset segments, here with
// held-out seeds instead of held-out dataset episodes). The planner only ever sees the goal's frame.
#ifndef SPARSEPLAN_BENCH_EVAL_GOAL_SOURCE_H_
#define SPARSEPLAN_BENCH_EVAL_GOAL_SOURCE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sim/env.h"
#include "sim/policy.h"

namespace sparseplan::eval {

enum class GoalSource { kRandomState, kSegment };

struct GoalSpec {
  GoalSource source = GoalSource::kRandomState;
  int segment_steps = 25;     // kSegment: env steps of the dataset policy (5 planned steps x frameskip 5)
  sim::ExpertOptions policy;  // kSegment: the expert's noise and speed, as in the datasets (sim/datagen.h)
  // kSegment: the segment begins after a uniform 0..start_offset_max steps of the same policy run, as the
  // reference evaluation's segments begin at a random offset into a dataset trajectory (0: at the reset).
  int start_offset_max = 0;
};

// "random" or "segment" -> the source; "auto" -> the env's default (DefaultGoalSource). InvalidArgument
// naming `field` otherwise.
absl::StatusOr<GoalSource> ParseGoalSource(absl::string_view name, const std::string& env_name,
                                           absl::string_view field = "--goal-source");
absl::string_view GoalSourceName(GoalSource source);
// Segments for the envs whose datasets come from a scripted expert (sim::DefaultPolicyKind: pusht,
// blockpush), random states else.
GoalSource DefaultGoalSource(const std::string& env_name);

// The goal state of an episode whose env has just been Reset, drawn from `seed`: Env::SampleGoalState(seed),
// or the end of a segment of the env's dataset policy (sim::MakeDatasetPolicy, begun with `seed`): the
// policy first runs a uniform 0..spec.start_offset_max steps (drawn from `seed`), and where that leaves the
// env is the episode's start; the goal is where spec.segment_steps more steps of the same run take it.
// Leaves the env at the episode's start state (for kRandomState: where it was).
absl::StatusOr<std::vector<double>> MakeGoalState(sim::Env& env, const GoalSpec& spec, uint64_t seed);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_GOAL_SOURCE_H_
