// Encoded frames and the contiguous engine inputs built from them: what the world model needs of a
// request's observations and goal, after decoding and encoding (server/frame_encoding.h).
#ifndef SPARSEPLAN_SERVER_ENCODED_FRAMES_H_
#define SPARSEPLAN_SERVER_ENCODED_FRAMES_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "core/model/rollout.h"
#include "server/goal_cache.h"

namespace sparseplan::server {

// One encoded frame: what the world model needs of an observation.
struct EncodedFrame {
  int64_t timestep = 0;
  std::vector<float> visual;         // (T, E), T = model.predictor_tokens() (P, or 1 for cls)
  std::vector<float> proprio;        // (Pd) normalized
  std::vector<float> cls_attention;  // (P) averaged over heads
};

// Contiguous engine inputs of one request: the history window and the goal (normalized, encoded).
struct ContextBuffers {
  std::vector<float> visual;                       // (F0, T, E)
  std::vector<float> proprio;                      // (F0, Pd)
  std::vector<float> actions;                      // (F0 - 1, fs*A) normalized executed actions
  std::vector<float> goal_visual;                  // (T, E)
  std::vector<float> goal_proprio;                 // (Pd)
  std::shared_ptr<const EncodedGoal> shared_goal;  // when set, the goal instead of goal_visual/goal_proprio
  std::vector<float> last_cls_attention;           // (P) of the newest frame, for the attention selector
  int frames = 0;                                  // F0

  // Appends one encoded frame's visual tokens and proprio.
  void Append(const EncodedFrame& f) {
    visual.insert(visual.end(), f.visual.begin(), f.visual.end());
    proprio.insert(proprio.end(), f.proprio.begin(), f.proprio.end());
    ++frames;
  }

  // A view over these buffers (the subset is filled in by the planner). REQUIRES: *this outlives it.
  RolloutContext Context() const {
    RolloutContext c;
    c.history_frames = frames;
    c.history_visual = visual.data();
    c.history_proprio = proprio.data();
    c.history_actions = actions.empty() ? nullptr : actions.data();
    c.goal_visual = shared_goal ? shared_goal->visual.data() : goal_visual.data();
    c.goal_proprio = shared_goal ? shared_goal->proprio.data() : goal_proprio.data();
    return c;
  }
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_ENCODED_FRAMES_H_
