#include "bench/eval/goal_source.h"

#include <memory>
#include <random>

#include "absl/strings/str_cat.h"
#include "sim/policy.h"
#include "sim/random.h"

namespace sparseplan::eval {

GoalSource DefaultGoalSource(const std::string& env_name) {
  return sim::DefaultPolicyKind(env_name) == "expert" ? GoalSource::kSegment : GoalSource::kRandomState;
}

absl::StatusOr<GoalSource> ParseGoalSource(absl::string_view name, const std::string& env_name,
                                           absl::string_view field) {
  if (name == "auto") return DefaultGoalSource(env_name);
  if (name == "random") return GoalSource::kRandomState;
  if (name == "segment") return GoalSource::kSegment;
  return absl::InvalidArgumentError(absl::StrCat(field, ": '", name, "' (expected auto, random or segment)"));
}

absl::string_view GoalSourceName(GoalSource source) {
  return source == GoalSource::kSegment ? "segment" : "random";
}

absl::StatusOr<std::vector<double>> MakeGoalState(sim::Env& env, const GoalSpec& spec, uint64_t seed) {
  if (spec.source == GoalSource::kRandomState) return env.SampleGoalState(seed);
  if (spec.segment_steps < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("goal segment_steps: ", spec.segment_steps, ", must be >= 1"));
  }
  absl::StatusOr<std::unique_ptr<sim::Policy>> policy = sim::MakeDatasetPolicy(env.name(), "", spec.policy);
  if (!policy.ok()) return policy.status();
  if (spec.start_offset_max < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("goal start_offset_max: ", spec.start_offset_max, ", must be >= 0"));
  }
  (*policy)->Begin(env, seed);
  std::mt19937_64 rng(sim::MixSeed(seed, 1));
  const int offset = std::uniform_int_distribution<int>(0, spec.start_offset_max)(rng);
  for (int i = 0; i < offset; ++i) {
    if (auto obs = env.Step((*policy)->Act(env)); !obs.ok()) return obs.status();
  }
  const std::vector<double> start = env.State();
  for (int i = 0; i < spec.segment_steps; ++i) {
    if (auto obs = env.Step((*policy)->Act(env)); !obs.ok()) return obs.status();
  }
  std::vector<double> goal = env.State();
  if (absl::Status st = env.SetState(start); !st.ok()) return st;
  return goal;
}

}  // namespace sparseplan::eval
