// Policy: chooses actions for data generation and for the viewer. The random policy draws i.i.d.
// uniform actions inside the env's bounds (the reference's PointMaze data); the heading walk moves with
// a persistent, slowly turning heading (the reference's Wall data); scripted experts live in
// sim/experts.h.
#ifndef SPARSEPLAN_SIM_POLICY_H_
#define SPARSEPLAN_SIM_POLICY_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/ops/rng.h"
#include "sim/env.h"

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
  Rng rng_{0};
};

// A walk with a persistent heading, open loop, for 2-d velocity actions: each step turns the heading by
// a von Mises draw of concentration `turn_concentration` (the reference's Wall data: 1 / 0.2 = 5) and
// moves along it with a length drawn from a normal (`length_mean`, `length_std`) truncated to
// [length_low, length_high], in units of the action bound (the reference: 1.0 +- 0.4 in [0.2, 1.8] of
// its 2 px step). Against a wall the agent keeps pushing until the heading turns away, so its
// trajectories run into and along walls instead of jittering in place. REQUIRES: action_dim 2, bounds
// symmetric; 0 < length_low <= length_high <= 1.
struct HeadingWalkOptions {
  double turn_concentration = 5.0;
  double length_mean = 0.6;
  double length_std = 0.3;
  double length_low = 0.1;
  double length_high = 1.0;
};

class HeadingWalkPolicy : public Policy {
 public:
  explicit HeadingWalkPolicy(HeadingWalkOptions options = {}) : options_(options) {}
  void Begin(const Env& env, uint64_t seed) override;
  std::vector<double> Act(const Env& env) override;

 private:
  HeadingWalkOptions options_;
  Rng rng_{0};
  double heading_ = 0;
};

// One draw from the von Mises distribution with mean 0 and concentration kappa >= 0 (Best and Fisher's
// rejection sampler), in (-pi, pi]; kappa 0 is uniform.
double SampleVonMises(Rng& rng, double kappa);

// The knobs of a scripted expert's data (sim/experts.h): how noisy and how fast it acts. The defaults give
// the reference's PushT demonstrations' action scale (std about 0.2, i.e. 20 px per step); the first
// PushT datasets used noise 0.3 and steps up to 1.0 (std 0.44).
struct ExpertOptions {
  double action_noise = 0.1;  // std of the Gaussian noise added to each action component (action units)
  double max_step = 0.3;      // largest pusher target offset per step (table units, 1 = 100 px)
};

// The reference's data policy for `env_name`: kind "random", "walk" (HeadingWalkPolicy with its
// defaults), "expert" (a scripted expert acting with `expert`: sim/experts.h), or "" for the
// env's default (random for pointmaze, walk for wall, expert for pusht and blockpush). InvalidArgument when
// the env has no expert.
absl::StatusOr<std::unique_ptr<Policy>> MakeDatasetPolicy(const std::string& env_name,
                                                          const std::string& kind,
                                                          const ExpertOptions& expert = {});

// The kind MakeDatasetPolicy uses for "" ("random", "walk" or "expert").
std::string DefaultPolicyKind(const std::string& env_name);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_POLICY_H_
