// Local proposal policies for sparseplan-robot: a noisy scripted expert per env stands in for a VLA.
// Each request rolls the expert out K times from the robot's current state in a private copy of the env
// (physics only), with Gaussian noise on every action, and returns the K action chunks.
//
// Experts: PointMaze follows the shortest path through the maze's cells (PD on the point mass); Wall
// heads for the door, through it, then to the goal; PushT and Block Pushing use sim/experts.h.
#ifndef SPARSEPLAN_CLIENT_EXPERT_PROPOSALS_H_
#define SPARSEPLAN_CLIENT_EXPERT_PROPOSALS_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "client/proposal_source.h"
#include "sim/env.h"
#include "sim/policy.h"

namespace sparseplan::client {

// A closed-loop controller that drives an env toward a goal state.
class GoalController {
 public:
  virtual ~GoalController() = default;
  // The next action for env's current state (inside the bounds).
  virtual std::vector<double> Act(const sim::Env& env) = 0;
};

// The controller for `env_name` toward `goal_state` (a state vector of the env). `goal_seed` is the
// seed the goal was drawn with (env.SampleGoalState(sim::MixSeed(goal_seed, 0))), which the PushT and
// Block Pushing experts use to find it. `variant` is the env's layout variant (PointMaze). Errors:
// InvalidArgument for an env without an expert or a goal of the wrong size.
absl::StatusOr<std::unique_ptr<GoalController>> MakeGoalController(const std::string& env_name,
                                                                   const std::string& variant,
                                                                   const sim::Env& env,
                                                                   const std::vector<double>& goal_state,
                                                                   uint64_t goal_seed);

struct ExpertProposalOptions {
  int num_candidates = 8;  // K rollouts per observation
  double noise = 0.1;      // std of the Gaussian noise on each action component (action units)
  uint64_t seed = 0;       // noise seed; each request mixes in its observation's timestep
};

// Borrows `robot_env` (the env being controlled, read at Request time: the state of the observation).
class ExpertProposalSource final : public InlineProposalSource {
 public:
  // `planning_env` is a private env of the same kind, used for the rollouts (render off is fine).
  static absl::StatusOr<std::unique_ptr<ExpertProposalSource>> Create(const sim::Env& robot_env,
                                                                      std::unique_ptr<sim::Env> planning_env,
                                                                      const std::string& variant,
                                                                      const ExpertProposalOptions& options);
  // Sets the goal of the episode that starts (call after the robot env's Reset).
  absl::Status SetGoal(const std::vector<double>& goal_state, uint64_t goal_seed);

 protected:
  absl::StatusOr<v1::FloatArray> Propose(const ProposalRequest& request) override;

 private:
  ExpertProposalSource(const sim::Env& robot_env, std::unique_ptr<sim::Env> planning_env, std::string variant,
                       const ExpertProposalOptions& options)
      : robot_env_(robot_env),
        env_(std::move(planning_env)),
        variant_(std::move(variant)),
        options_(options) {}

  const sim::Env& robot_env_;
  std::unique_ptr<sim::Env> env_;
  std::string variant_;
  ExpertProposalOptions options_;
  std::vector<double> goal_;
  uint64_t goal_seed_ = 0;
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_EXPERT_PROPOSALS_H_
