// The sims' random streams: MixSeed and the Rng draws the envs and policies make (Next, Uniform,
// Uniform(lo, hi), Normal, UniformInt), pinned to the values sim/random.h's former SimRandom produced
// (checked draw by draw against Rng for 10 seeds x 20000 draws before it was deleted, and against an
// independent Python SplitMix64). Datasets, evaluation seeds and training batches depend on them: a
// change here is a change of every dataset.
#include "sim/random.h"

#include <cstdint>
#include <vector>

#include "core/ops/rng.h"
#include "gtest/gtest.h"

namespace sparseplan::sim {
namespace {

TEST(MixSeedTest, PinnedValues) {
  EXPECT_EQ(MixSeed(0, 0), 0x2d0f28c7e7e786b2ull);
  EXPECT_EQ(MixSeed(7, 0), 0x6078bf180ff8632full);
  EXPECT_EQ(MixSeed(7, 1), 0x3e1bd7240451c38aull);
  EXPECT_EQ(MixSeed(7, 2), 0xdcfa1426c230ef5full);
  EXPECT_EQ(MixSeed(42, 1000), 0x47c4e0bc4e62563full);
  EXPECT_EQ(MixSeed(12345, 3), 0x2d77e9fcf8dc627eull);
}

// One draw of each kind, in this order, from Rng(seed).
struct Draws {
  uint64_t next;
  double uniform, uniform_pm2, normal;
  uint64_t uniform_int_196;
};

Draws DrawEach(uint64_t seed) {
  Rng r(seed);
  Draws d;
  d.next = r.Next();
  d.uniform = r.Uniform();
  d.uniform_pm2 = r.Uniform(-2.0, 2.0);
  d.normal = r.Normal();
  d.uniform_int_196 = r.UniformInt(196);
  return d;
}

TEST(SimStreamTest, PinnedDraws) {
  struct Pin {
    uint64_t seed;
    Draws want;
  };
  const std::vector<Pin> pins = {
      {0, {0xe220a8397b1dcdafull, 0x1.b9e279aa86e58p-2, -0x1.e4ee8b9dffdbp+0, 0x1.0b34218d0cf5fp+1, 170}},
      {42, {0xbdd732262feb6e95ull, 0x1.477f199d93378p-3, -0x1.c56cc54767834p-1, 0x1.c8f1e11a82c35p-1, 74}},
      {7, {0x63cbe1e459320dd7ull, 0x1.130f35fd0f18p-6, 0x1.9a610202eac4ap+0, -0x1.438e83608827cp+0, 41}},
  };
  for (const Pin& p : pins) {
    const Draws got = DrawEach(p.seed);
    EXPECT_EQ(got.next, p.want.next) << "seed " << p.seed;
    // Exact equality: the streams must be bitwise stable, not merely close.
    EXPECT_EQ(got.uniform, p.want.uniform) << "seed " << p.seed;
    EXPECT_EQ(got.uniform_pm2, p.want.uniform_pm2) << "seed " << p.seed;
    EXPECT_EQ(got.normal, p.want.normal) << "seed " << p.seed;
    EXPECT_EQ(got.uniform_int_196, p.want.uniform_int_196) << "seed " << p.seed;
  }
}

}  // namespace
}  // namespace sparseplan::sim
