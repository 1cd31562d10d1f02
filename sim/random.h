// MixSeed: how the sims derive the seeds of independent sub-streams (episode i of a dataset, an
// episode's goal, its policy, ...). The streams themselves are core/ops/rng.h's Rng, the engine's one
// random source. Datasets (sim/datagen.h: episode i's seed is MixSeed(seed, i)), evaluation seeds and
// training batches depend on these values; tests/sim/random_test.cc pins them.
#ifndef SPARSEPLAN_SIM_RANDOM_H_
#define SPARSEPLAN_SIM_RANDOM_H_

#include <cstdint>

#include "core/ops/rng.h"

namespace sparseplan::sim {

// The first draw of an Rng seeded with `seed` ^ (0xD1B54A32D192ED03 * (stream + 1)). Pure; thread-safe.
inline uint64_t MixSeed(uint64_t seed, uint64_t stream) {
  Rng r(seed ^ (0xD1B54A32D192ED03ull * (stream + 1)));
  return r.Next();
}

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_RANDOM_H_
