// SimRandom: the sims' seeded random stream (SplitMix64, the same algorithm as core/ops/rng.h), kept
// header-only so sim/ does not depend on the engine library. Uniform and normal draws use only integer
// arithmetic, log, sqrt and cos, so sequences are identical on every run and thread.
// Thread safety: none; each episode owns its stream.
#ifndef SPARSEPLAN_SIM_RANDOM_H_
#define SPARSEPLAN_SIM_RANDOM_H_

#include <cmath>
#include <cstdint>
#include <numbers>

namespace sparseplan::sim {

class SimRandom {
 public:
  explicit SimRandom(uint64_t seed) : state_(seed) {}

  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1).
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Standard normal (Box-Muller, one value per two draws).
  double Normal() {
    const double u1 = Uniform(), u2 = Uniform();
    return std::sqrt(-2.0 * std::log(1.0 - u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  // Uniform integer in [0, n). REQUIRES: n > 0.
  uint64_t UniformInt(uint64_t n) { return Next() % n; }

 private:
  uint64_t state_;
};

// Derives independent seeds for sub-streams (episode i of a dataset, the goal of an episode, ...).
inline uint64_t MixSeed(uint64_t seed, uint64_t stream) {
  SimRandom r(seed ^ (0xD1B54A32D192ED03ull * (stream + 1)));
  return r.Next();
}

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_RANDOM_H_
