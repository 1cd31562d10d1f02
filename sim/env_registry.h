// MakeEnv: creates an environment by its registry name.
#ifndef SPARSEPLAN_SIM_ENV_REGISTRY_H_
#define SPARSEPLAN_SIM_ENV_REGISTRY_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "sim/env.h"

namespace sparseplan::sim {

// The registered names, in a stable order: "pointmaze", "wall", "pusht", "blockpush".
const std::vector<std::string>& EnvNames();

// Creates the env `name` (see EnvNames) with `options`. NotFound for an unknown name (the message lists
// the known ones); otherwise the env's own Create errors. Thread-safe.
absl::StatusOr<std::unique_ptr<Env>> MakeEnv(const std::string& name, const EnvOptions& options);

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_ENV_REGISTRY_H_
