// Scripted experts: closed-loop controllers that solve PushT and Block Pushing from the env state
// (the state layouts in sim/push_t.h and sim/block_push.h), with optional Gaussian action noise for data
// diversity (the reference's noisy expert data). Each episode's goal is SampleGoalState of the episode.
#ifndef SPARSEPLAN_SIM_EXPERTS_H_
#define SPARSEPLAN_SIM_EXPERTS_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "sim/planar_push.h"
#include "sim/policy.h"

namespace sparseplan::sim {

class Expert : public Policy {
 public:
  // Samples the episode's goal (env.SampleGoalState) and resets the controller.
  void Begin(const Env& env, uint64_t seed) override;
  // The controller's target offset, shortened to options.max_step, plus noise, clipped to the bounds.
  std::vector<double> Act(const Env& env) override;
  // The goal of the current episode (a state vector).
  const std::vector<double>& goal() const { return goal_; }

 protected:
  Expert(const ExpertOptions& options, const PlanarPushPlanner::Options& planner);
  // The pusher target for the current state.
  virtual void Target(const std::vector<double>& state, double* tx, double* ty) = 0;
  virtual void ResetController() {}

  PlanarPushPlanner& planner() { return planner_; }

 private:
  ExpertOptions options_;
  PlanarPushPlanner planner_;
  Rng rng_{0};
  std::vector<double> goal_;
};

// The expert for `env_name` ("pusht", "blockpush") acting with `options`. InvalidArgument for envs without
// an expert and for options out of range (noise < 0, max_step <= 0), naming the field.
absl::StatusOr<std::unique_ptr<Expert>> MakeExpert(const std::string& env_name, const ExpertOptions& options);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_EXPERTS_H_
