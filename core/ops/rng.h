// Rng: the engine's one random source, a SplitMix64 stream.
//
// Chosen because it is tiny, fast and trivially reproduced in the PyTorch reference (tests/reference),
// so sampled CEM candidates and random token subsets can be compared bit for bit:
//   state += 0x9E3779B97F4A7C15; z = state;
//   z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9; z = (z ^ (z >> 27)) * 0x94D049BB133111EB; return z ^ (z >> 31)
// Uniform() = (Next() >> 11) * 2^-53 in [0, 1); Uniform(lo, hi) = lo + (hi - lo) * Uniform();
// Normal() = sqrt(-2 ln(1 - U1)) * cos(2 pi U2) (Box-Muller, one value per two draws); UniformInt(n) =
// Next() % n. Only integer arithmetic, log, sqrt and cos, so a seed gives the same stream on every run and
// thread.
//
// The simulators (sim/) draw episode starts, goals and policy actions from it too (seeds derived with
// sim/random.h's MixSeed): datasets and evaluation seeds depend on the stream, which must never change.
//
// Thread safety: none; each request/session/episode owns its Rng.
#ifndef SPARSEPLAN_CORE_OPS_RNG_H_
#define SPARSEPLAN_CORE_OPS_RNG_H_

#include <cstdint>

namespace sparseplan {

class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}

  uint64_t Next();
  // Uniform double in [0, 1).
  double Uniform();
  // Uniform double in [lo, hi) (one draw).
  double Uniform(double lo, double hi);
  // Standard normal double.
  double Normal();
  // Uniform integer in [0, n). REQUIRES: n > 0.
  uint64_t UniformInt(uint64_t n);

  uint64_t state() const { return state_; }

 private:
  uint64_t state_;
};

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_OPS_RNG_H_
