// Env: the interface of a simulated environment (PointMaze, Wall, PushT, Block Pushing).
//
// An episode starts with Reset(seed) and advances with Step(action). Observations are an RGB frame of
// EnvOptions::image_size squared pixels plus a proprioception vector. The state vector (State/SetState)
// holds everything needed to reproduce a frame and continue the episode; goals are state vectors too,
// rendered by SetState + Render.
//
// Determinism: the same seed followed by the same actions gives bitwise-identical states and frames, in
// any process and on any thread. Thread safety: an Env is used by one thread at a time; distinct Envs
// run concurrently.
#ifndef SPARSEPLAN_SIM_ENV_H_
#define SPARSEPLAN_SIM_ENV_H_

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace sparseplan::sim {

struct EnvOptions {
  int image_size = 224;         // frames are image_size x image_size RGB (64 and 224 are the usual sizes)
  bool render = true;           // false: observations carry an empty frame (physics-only, much faster)
  int multisamples = 0;         // offscreen MSAA samples; 0 keeps frames sharp and cheap
  std::string assets_dir = "";  // folder of the MJCF files; empty: the source tree's sim/assets
  std::string variant = "";     // env-specific layout: pointmaze "umaze" (default) or "medium"
};

struct Observation {
  std::vector<uint8_t> rgb;     // (H, W, 3), top row first; empty when EnvOptions::render is false
  std::vector<double> proprio;  // (proprio_dim)
};

struct ActionBounds {
  std::vector<double> low;   // (action_dim)
  std::vector<double> high;  // (action_dim)
};

class Env {
 public:
  virtual ~Env() = default;

  // Registry name ("pointmaze", "wall", "pusht", "blockpush").
  virtual const std::string& name() const = 0;
  virtual int image_size() const = 0;
  virtual int action_dim() const = 0;
  virtual int state_dim() const = 0;
  virtual int proprio_dim() const = 0;
  // Actions outside the bounds are clipped to them by Step.
  virtual ActionBounds action_bounds() const = 0;
  // Physics seconds that one Step advances.
  virtual double control_dt() const = 0;

  // Starts an episode whose initial state (and any per-episode layout) is drawn from `seed` alone.
  virtual absl::StatusOr<Observation> Reset(uint64_t seed) = 0;

  // Applies one action (clipped to the bounds). InvalidArgument for a wrong size or non-finite values;
  // FailedPrecondition when the simulation became unstable (the env must then be Reset) or before the
  // first Reset.
  virtual absl::StatusOr<Observation> Step(std::span<const double> action) = 0;

  // Renders the current state into `rgb` (image_size^2 * 3 bytes, (H, W, 3) top row first). Works even
  // when EnvOptions::render is false.
  virtual absl::Status Render(std::span<uint8_t> rgb) = 0;

  // The current state, (state_dim); see each env's header for the layout.
  virtual std::vector<double> State() const = 0;
  // Replaces the current state (velocities included). InvalidArgument for a wrong size.
  virtual absl::Status SetState(std::span<const double> state) = 0;
  virtual std::vector<double> Proprio() const = 0;

  // `state` with every velocity zero (goal states are at rest: SampleGoalState draws them so). Leaves the
  // env in that state. InvalidArgument for a wrong size.
  virtual absl::StatusOr<std::vector<double>> RestingState(std::span<const double> state) = 0;
  // Draws a goal state from `seed` (deterministic given the seed and the current episode: Wall's goals lie
  // in the room the agent is not in, behind the current door).
  virtual std::vector<double> SampleGoalState(uint64_t seed) const = 0;
  // An evaluation episode's start state drawn from `seed` the way the reference evaluation draws it, for
  // envs whose reference evaluation does not start from Reset's own state (PointMaze: a random free
  // position with a random velocity); nullopt elsewhere. Deterministic given the seed and the current
  // episode. Datasets always start from Reset.
  virtual std::optional<std::vector<double>> SampleStartState(uint64_t seed) const {
    (void)seed;
    return std::nullopt;
  }
  // Whether the current state satisfies `goal` within the env's tolerance. REQUIRES: goal has state_dim.
  virtual bool IsSuccess(std::span<const double> goal) const = 0;
  // A continuous distance to `goal`, zero at the goal (units in each env's header).
  virtual double DistanceToGoal(std::span<const double> goal) const = 0;
};

}  // namespace sparseplan::sim

#endif  // SPARSEPLAN_SIM_ENV_H_
