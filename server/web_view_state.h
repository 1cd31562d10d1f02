// SessionViewState: what a Stream session keeps for the live web view (server/web_view.h): its latest
// answered observation (the frame as the encoder saw it, the token subset, costs and drop ratio of the
// plan made for it, the server's timings) and the server time of its recent observations.
//
// Memory is bounded per session: one frame at the model's image size (image_size^2 x 3 bytes, 12 KiB for
// the embedded 64 px models; less than one of the session's encoded frames), at most 1024 costs (K
// ranked candidates, or the lowest kMaxCemCosts of a CEM search's last iteration) and one per CEM
// iteration, P token indices and kMaxLatencies latencies.
#ifndef SPARSEPLAN_SERVER_WEB_VIEW_STATE_H_
#define SPARSEPLAN_SERVER_WEB_VIEW_STATE_H_

#include <cstdint>
#include <deque>
#include <vector>

#include "core/io/model_config.h"
#include "server/imagination.h"
#include "server/request_decoder.h"
#include "sparseplan/v1/planner.pb.h"

namespace sparseplan::server {

// One answered observation as the web view shows it. A plain value: copied out under the session's lock.
struct ObservationView {
  int64_t timestep = -1;  // the observation's; -1: none yet
  DecodedImage frame;     // its image, RGB at the model's image size (empty pixels: not kept)
  // The plan: a ranking of the robot's candidates, or a CEM search.
  bool ranked = false;
  // Ranked: each candidate's cost (K, the robot's order). CEM: the last iteration's candidates' costs,
  // lowest first (at most kMaxCemCosts of them).
  std::vector<float> costs;
  std::vector<float> iteration_best;  // CEM: the lowest cost of each iteration
  int best_index = -1;                // ranked: the candidate returned; CEM: -1
  int cem_iterations = 0;             // CEM: iterations run
  // The token subset the plan imagined with: patch indices (S) into the G x G grid of P patches.
  std::vector<int32_t> kept_tokens;
  int grid = 0;               // G
  int num_patches = 0;        // P
  bool single_token = false;  // a CLS-token model: one token, no patch mask
  float drop_ratio = 0;
  bool chosen_by_budget = false;
  float observed_cost = 0;  // the reply's cost between the frame and the goal
  v1::ServerTimings timings;
};

// Not thread-safe: a Session holds one under its mutex.
struct SessionViewState {
  static constexpr int kMaxLatencies = 128;
  static constexpr int kMaxCemCosts = 1024;

  ObservationView latest;
  int64_t observations = 0;         // observations answered with a chunk
  std::deque<double> latencies_ms;  // the server time (total_ms) of the last kMaxLatencies, oldest first

  // Keeps `observation` as the latest and counts it, its total time among the recent latencies.
  void Note(ObservationView observation);
};

// The view of an answered observation: `frame` (moved in), the plan's costs and token subset from `im`,
// the drop ratio, timings and observed cost from the `reply` made of it.
ObservationView ViewOfReply(const Imagined& im, const io::ModelConfig& config,
                            const v1::ActionChunkReply& reply, DecodedImage frame);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_WEB_VIEW_STATE_H_
