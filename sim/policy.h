// Policy: chooses actions for data generation and for the viewer. The random policy draws i.i.d.
// uniform actions inside the env's bounds (the reference's PointMaze and Wall data); scripted experts
// live in sim/experts.h.
#ifndef SPARSEPLAN_SIM_POLICY_H_
#define SPARSEPLAN_SIM_POLICY_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "sim/env.h"
#include "sim/random.h"

namespace sparseplan::sim {

class Policy {
 public:
  virtual ~Policy() = default;
  // Starts an episode; `env` has just been Reset. All randomness of the episode comes from `seed`.
  virtual void Begin(const Env& env, uint64_t seed) = 0;
  // The next action for the env's current state, (action_dim), inside the bounds.
  virtual std::vector<double> Act(const Env& env) = 0;
};

class RandomPolicy : public Policy {
 public:
  void Begin(const Env& env, uint64_t seed) override;
  std::vector<double> Act(const Env& env) override;

 private:
  SimRandom rng_{0};
};

// The reference's data policy for `env_name`: kind "random", "expert" (a noisy scripted expert, noise =
// action_noise std in action units), or "" for the env's default (random for pointmaze and wall, expert
// for pusht and blockpush). InvalidArgument when the env has no expert.
absl::StatusOr<std::unique_ptr<Policy>> MakeDatasetPolicy(const std::string& env_name,
                                                          const std::string& kind, double action_noise);

// The kind MakeDatasetPolicy uses for "" ("random" or "expert").
std::string DefaultPolicyKind(const std::string& env_name);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_POLICY_H_
