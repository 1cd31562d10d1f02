#include "sim/policy.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "sim/experts.h"

namespace sparseplan::sim {

void RandomPolicy::Begin(const Env&, uint64_t seed) { rng_ = Rng(seed); }

std::vector<double> RandomPolicy::Act(const Env& env) {
  const ActionBounds bounds = env.action_bounds();
  std::vector<double> action(bounds.low.size());
  for (size_t i = 0; i < action.size(); ++i) action[i] = rng_.Uniform(bounds.low[i], bounds.high[i]);
  return action;
}

double SampleVonMises(Rng& rng, double kappa) {
  constexpr double kPi = std::numbers::pi;
  if (kappa < 1e-8) return rng.Uniform(-kPi, kPi);
  const double tau = 1.0 + std::sqrt(1.0 + 4.0 * kappa * kappa);
  const double rho = (tau - std::sqrt(2.0 * tau)) / (2.0 * kappa);
  const double r = (1.0 + rho * rho) / (2.0 * rho);
  for (;;) {
    const double z = std::cos(kPi * rng.Uniform());
    const double f = (1.0 + r * z) / (r + z);
    const double c = kappa * (r - f);
    const double u = rng.Uniform();
    if (c * (2.0 - c) - u > 0.0 || std::log(c / u) + 1.0 - c >= 0.0) {
      const double theta = std::acos(std::clamp(f, -1.0, 1.0));
      return rng.Uniform() < 0.5 ? -theta : theta;
    }
  }
}

void HeadingWalkPolicy::Begin(const Env&, uint64_t seed) {
  rng_ = Rng(seed);
  heading_ = rng_.Uniform(-std::numbers::pi, std::numbers::pi);
}

std::vector<double> HeadingWalkPolicy::Act(const Env& env) {
  const ActionBounds bounds = env.action_bounds();
  heading_ =
      std::remainder(heading_ + SampleVonMises(rng_, options_.turn_concentration), 2.0 * std::numbers::pi);
  double length = options_.length_low;
  for (int tries = 0; tries < 64; ++tries) {  // truncated normal by rejection (the window holds most mass)
    const double v = options_.length_mean + options_.length_std * rng_.Normal();
    if (v >= options_.length_low && v <= options_.length_high) {
      length = v;
      break;
    }
  }
  std::vector<double> action = {length * std::cos(heading_) * bounds.high[0],
                                length * std::sin(heading_) * bounds.high[1]};
  for (size_t i = 0; i < action.size(); ++i) action[i] = std::clamp(action[i], bounds.low[i], bounds.high[i]);
  return action;
}

std::string DefaultPolicyKind(const std::string& env_name) {
  if (env_name == "pusht" || env_name == "blockpush") return "expert";
  return env_name == "wall" ? "walk" : "random";
}

absl::StatusOr<std::unique_ptr<Policy>> MakeDatasetPolicy(const std::string& env_name,
                                                          const std::string& kind,
                                                          const ExpertOptions& expert) {
  const std::string k = kind.empty() ? DefaultPolicyKind(env_name) : kind;
  if (k == "random") return std::unique_ptr<Policy>(std::make_unique<RandomPolicy>());
  if (k == "walk") return std::unique_ptr<Policy>(std::make_unique<HeadingWalkPolicy>());
  if (k == "expert") {
    absl::StatusOr<std::unique_ptr<Expert>> made = MakeExpert(env_name, expert);
    if (!made.ok()) return made.status();
    return std::unique_ptr<Policy>(*std::move(made));
  }
  return absl::InvalidArgumentError(absl::StrCat("policy '", kind, "' (expected random, walk or expert)"));
}

}  // namespace sparseplan::sim
