// Evaluation reports: per-cell aggregates of episode results, written as JSON, a Markdown table and PNG
// plots (success and time per MPC step against drop ratio, with 95% Wilson intervals).
#ifndef SPARSEPLAN_BENCH_EVAL_REPORT_H_
#define SPARSEPLAN_BENCH_EVAL_REPORT_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "bench/eval/episode.h"
#include "bench/eval/wilson.h"
#include "nlohmann/json.hpp"

namespace sparseplan::eval {

// One configuration under evaluation: a model, a planner kind and a drop ratio.
struct Cell {
  std::string model;    // model label (its folder name)
  std::string planner;  // "model", "sim-state", "sim-latent"
  double drop_ratio = 0;
  bool cls = false;      // a CLS-token model (drop ratio does not apply)
  double stop_cost = 0;  // the stopping rule's threshold (0: off)
  std::string label() const;
};

struct EpisodeRecord {
  int episode = 0;
  uint64_t reset_seed = 0, goal_seed = 0;
  EpisodeResult result;
};

struct CellSummary {
  int episodes = 0, reached = 0, final_success = 0, stopped = 0;
  RateInterval reached_rate, final_rate;
  double median_step_s = 0, mean_step_s = 0, p99_step_s = 0;
  double mean_final_distance = 0;
  int kept_tokens = 0;
  int64_t env_steps = 0, underruns = 0, stale_rows = 0;
};

CellSummary Summarize(const std::vector<EpisodeRecord>& episodes);

nlohmann::json CellJson(const Cell& cell, const CellSummary& s, const std::vector<EpisodeRecord>& episodes);

// The Markdown table of all cells (one row each).
std::string MarkdownTable(const std::vector<Cell>& cells, const std::vector<CellSummary>& summaries,
                          bool realtime);

// success.png (reached, with Wilson intervals) and time.png (median seconds per MPC step) in `dir`, one
// series per (model, planner) over drop ratio; CLS models and sim-state appear as flat reference lines.
absl::Status WritePlots(const std::string& dir, const std::vector<Cell>& cells,
                        const std::vector<CellSummary>& summaries);

// A contact sheet of an episode's frames (every `every` steps, up to 48 tiles) with the goal frame first.
absl::Status WriteContactSheet(const std::string& path, const std::vector<uint8_t>& goal_rgb,
                               const std::vector<std::vector<uint8_t>>& frames, int image_size, int every);

}  // namespace sparseplan::eval

#endif  // SPARSEPLAN_BENCH_EVAL_REPORT_H_
