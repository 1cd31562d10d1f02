#include "sim/policy.h"

#include "absl/strings/str_cat.h"
#include "sim/experts.h"

namespace sparseplan::sim {

void RandomPolicy::Begin(const Env&, uint64_t seed) { rng_ = SimRandom(seed); }

std::vector<double> RandomPolicy::Act(const Env& env) {
  const ActionBounds bounds = env.action_bounds();
  std::vector<double> action(bounds.low.size());
  for (size_t i = 0; i < action.size(); ++i) action[i] = rng_.Uniform(bounds.low[i], bounds.high[i]);
  return action;
}

std::string DefaultPolicyKind(const std::string& env_name) {
  return env_name == "pusht" || env_name == "blockpush" ? "expert" : "random";
}

absl::StatusOr<std::unique_ptr<Policy>> MakeDatasetPolicy(const std::string& env_name,
                                                          const std::string& kind, double action_noise) {
  const std::string k = kind.empty() ? DefaultPolicyKind(env_name) : kind;
  if (k == "random") return std::unique_ptr<Policy>(std::make_unique<RandomPolicy>());
  if (k == "expert") {
    absl::StatusOr<std::unique_ptr<Expert>> expert = MakeExpert(env_name, action_noise);
    if (!expert.ok()) return expert.status();
    return std::unique_ptr<Policy>(*std::move(expert));
  }
  return absl::InvalidArgumentError(absl::StrCat("policy '", kind, "' (expected random or expert)"));
}

}  // namespace sparseplan::sim
