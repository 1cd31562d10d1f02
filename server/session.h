// Session: one robot's Stream state on this server (a cache, never the only copy: clients can always
// resend their goal and recent observations, on any replica), with the windowing rules of a stream:
// which observations and executed actions are kept, and the history window a plan starts from.
#ifndef SPARSEPLAN_SERVER_SESSION_H_
#define SPARSEPLAN_SERVER_SESSION_H_

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "core/imagine/selectors.h"
#include "server/encoded_frames.h"
#include "server/model_repository.h"
#include "server/request_decoder.h"
#include "server/web_view_state.h"

namespace sparseplan::server {

// Fields below mu are guarded by it. Requests on one session are sequential (its stream reads the next
// observation after answering one); the lock is held only while the state is read or changed, never
// while frames are encoded or imagined, so the idle sweeper never waits on a planning request.
struct Session {
  // Set by Open, then constant.
  std::string id;
  std::shared_ptr<const HostedModel> model;
  DecodedSettings settings;
  int chunk_size = 0;  // raw actions per reply

  absl::Mutex mu;
  EncodedFrame goal ABSL_GUARDED_BY(mu);
  std::map<int64_t, EncodedFrame> frames ABSL_GUARDED_BY(mu);         // by timestep, pruned to the window
  std::map<int64_t, std::vector<float>> actions ABSL_GUARDED_BY(mu);  // raw (A) executed at timestep
  std::unique_ptr<TokenSelector> selector ABSL_GUARDED_BY(mu);
  std::vector<float> warm_plan ABSL_GUARDED_BY(mu);  // (H, fs*A) normalized, for warm starts
  int64_t warm_plan_timestep ABSL_GUARDED_BY(mu) = -1;
  uint64_t plans ABSL_GUARDED_BY(mu) = 0;  // CEM plans made: the next plan's MpcStepSeed step
  int64_t last_timestep ABSL_GUARDED_BY(mu) = -1;
  absl::Time last_used ABSL_GUARDED_BY(mu);
  bool imagining ABSL_GUARDED_BY(mu) = false;  // a request imagines without the lock: not idle
  SessionViewState view ABSL_GUARDED_BY(mu);   // the latest answered observation, for the web view

  // The oldest timestep a window ending at t can use (num_hist frames of frameskip steps).
  int64_t OldestUseful(int64_t t) const;
  // Records observation `frame` (its timestep t after last_timestep) and the n raw executed actions
  // (n x A) that end at t, keeping only the actions a window can still use.
  void Record(EncodedFrame frame, const float* executed, int64_t n) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu);
  // Takes back the last Record (t, n): the client may resend the same observation after a failed plan.
  // previous_timestep: last_timestep before it.
  void Unrecord(int64_t t, int64_t n, int64_t previous_timestep) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu);
  // The history window ending at the recorded frame t: frames t, t - fs, ... while the frame and every
  // action in between are known, oldest first, as engine inputs (actions normalized), with the goal.
  // REQUIRES: frame t is recorded.
  ContextBuffers Window(int64_t t) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu);
  // The warm start of a CEM plan at t (settings.warm_start): the last plan shifted by the frames since it
  // (ShiftedPlan), empty when none carries over.
  std::vector<float> WarmStart(int64_t t, int horizon) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu);
  // Forgets what no window after t can use.
  void Prune(int64_t t) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu);
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_SESSION_H_
