#include "core/model/rollout.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"

namespace sparseplan {
namespace {

// One candidate being imagined: which problem, which candidate, and how many frames its ring holds.
struct Item {
  const RolloutProblem* problem;
  int candidate;
  int frames_in_ring;
  int64_t ring_offset;  // floats into scratch.ring
  int64_t goal_emb_offset;
};

// Runs one chunk of items (their rings fit the chunk budget) through all their steps, with `scratch`'s
// ring, input and predictor buffers; goal_emb holds the goal proprio embeddings of every problem.
void RunChunk(const WorldModel& model, std::span<Item> items, int64_t ring_rows, const float* goal_emb_all,
              RolloutScratch& scratch, ComputePool& pool, RolloutStats* stats) {
  const io::ModelConfig& c = model.config();
  const int T = c.predictor_tokens(), E = c.encoder.width, D = c.token_width(),
            num_hist = c.predictor.num_hist;
  const int pe = c.proprio.emb_dim, fsA = c.step_action_dim();
  const int proprio_off = E, action_off = E + pe;
  StageTimes* times = stats ? &stats->times : nullptr;
  scratch.ring.resize(static_cast<size_t>(ring_rows) * D);
  scratch.input.resize(static_cast<size_t>(ring_rows) * D);

  {
    // Observed frames become tokens [visual of kept tokens | proprio emb | action emb]; the last
    // observed frame carries the candidate's first action.
    ScopedStageTimer t(SPARSEPLAN_STAGE(times, norm_other));
    for (Item& it : items) {
      const RolloutContext& ctx = it.problem->context;
      const int S = static_cast<int>(ctx.subset.size());
      const float* chunk =
          it.problem->candidates + static_cast<int64_t>(it.candidate) * it.problem->horizon * fsA;
      float* ring = scratch.ring.data() + it.ring_offset;
      for (int f = 0; f < ctx.history_frames; ++f) {
        float proprio_emb[64], action_emb[64];
        model.EmbedProprio(ctx.history_proprio + static_cast<int64_t>(f) * c.proprio.dim, 1, proprio_emb, pe);
        const float* act =
            f + 1 < ctx.history_frames ? ctx.history_actions + static_cast<int64_t>(f) * fsA : chunk;
        model.EmbedActions(act, 1, action_emb, c.action.emb_dim);
        for (int i = 0; i < S; ++i) {
          float* tok = ring + (static_cast<int64_t>(f) * S + i) * D;
          std::memcpy(tok, ctx.history_visual + (static_cast<int64_t>(f) * T + ctx.subset[i]) * E,
                      E * sizeof(float));
          std::memcpy(tok + proprio_off, proprio_emb, pe * sizeof(float));
          std::memcpy(tok + action_off, action_emb, c.action.emb_dim * sizeof(float));
        }
      }
      it.frames_in_ring = ctx.history_frames;
    }
  }

  int max_h = 0;
  for (const Item& it : items) max_h = std::max(max_h, it.problem->horizon);
  for (int step = 0; step < max_h; ++step) {
    // Pack the window (the last min(num_hist, frames) frames) of every active item.
    scratch.samples.clear();
    int64_t rows = 0;
    for (const Item& it : items) {
      if (step >= it.problem->horizon) continue;
      const int S = static_cast<int>(it.problem->context.subset.size());
      const int F = it.frames_in_ring;
      std::memcpy(scratch.input.data() + rows * D, scratch.ring.data() + it.ring_offset,
                  static_cast<size_t>(F) * S * D * sizeof(float));
      scratch.samples.push_back({rows, F, S, it.problem->context.subset.data(), nullptr});
      rows += static_cast<int64_t>(F) * S;
    }
    model.predictor().Forward(scratch.samples, scratch.input.data(), rows, scratch.predictor, pool, times);
    if (stats) {
      ++stats->predictor_calls;
      stats->samples += static_cast<int64_t>(scratch.samples.size());
      stats->tokens += rows;
    }

    ScopedStageTimer t(SPARSEPLAN_STAGE(times, norm_other));
    size_t sample_index = 0;
    for (Item& it : items) {
      if (step >= it.problem->horizon) continue;
      const PredictorSample& smp = scratch.samples[sample_index++];
      const RolloutProblem& p = *it.problem;
      const int S = smp.tokens_per_frame;
      const float* predicted =
          scratch.input.data() + (smp.row_offset + static_cast<int64_t>(smp.frames - 1) * S) * D;
      if (step + 1 < p.horizon) {
        // Slide: drop the oldest frame when the ring is full, append the prediction with the next action.
        float* ring = scratch.ring.data() + it.ring_offset;
        const size_t frame_floats = static_cast<size_t>(S) * D;
        if (it.frames_in_ring == num_hist) {
          std::memmove(ring, ring + frame_floats, (num_hist - 1) * frame_floats * sizeof(float));
          --it.frames_in_ring;
        }
        float* dst = ring + it.frames_in_ring * frame_floats;
        std::memcpy(dst, predicted, frame_floats * sizeof(float));
        float action_emb[64];
        const float* next = p.candidates + (static_cast<int64_t>(it.candidate) * p.horizon + step + 1) * fsA;
        model.EmbedActions(next, 1, action_emb, c.action.emb_dim);
        for (int i = 0; i < S; ++i)
          std::memcpy(dst + i * D + action_off, action_emb, c.action.emb_dim * sizeof(float));
        ++it.frames_in_ring;
        continue;
      }
      // Final prediction: cost over the kept tokens (the one CLS token of a CLS-token model), proprio
      // from the first kept token.
      const RolloutContext& ctx = p.context;
      double visual = 0;
      for (int i = 0; i < S; ++i) {
        const float* a = predicted + static_cast<int64_t>(i) * D;
        const float* g = ctx.goal_visual + static_cast<int64_t>(ctx.subset[i]) * E;
        for (int k = 0; k < E; ++k) {
          const double d = static_cast<double>(a[k]) - g[k];
          visual += d * d;
        }
      }
      double proprio = 0;
      const float* goal_emb = goal_emb_all + it.goal_emb_offset;
      for (int k = 0; k < pe; ++k) {
        const double d = static_cast<double>(predicted[proprio_off + k]) - goal_emb[k];
        proprio += d * d;
      }
      const double alpha = ctx.alpha >= 0 ? ctx.alpha : c.alpha;
      p.costs[it.candidate] =
          static_cast<float>(visual / (static_cast<double>(S) * E) + alpha * proprio / std::max(pe, 1));
      if (p.final_tokens) {
        std::memcpy(p.final_tokens + static_cast<int64_t>(it.candidate) * S * D, predicted,
                    static_cast<size_t>(S) * D * sizeof(float));
      }
    }
  }
}

}  // namespace

absl::Status ValidateRolloutProblem(const WorldModel& model, const RolloutProblem& p) {
  const io::ModelConfig& c = model.config();
  const RolloutContext& ctx = p.context;
  const int num_hist = c.predictor.num_hist, T = c.predictor_tokens();
  if (ctx.history_frames < 1 || ctx.history_frames > num_hist) {
    return absl::InvalidArgumentError(
        absl::StrCat("history: ", ctx.history_frames, " frames, the model needs 1..", num_hist));
  }
  if (!ctx.history_visual || !ctx.history_proprio || !ctx.goal_visual || !ctx.goal_proprio ||
      (ctx.history_frames > 1 && !ctx.history_actions)) {
    return absl::InvalidArgumentError("rollout context: missing history or goal buffers");
  }
  const char* what = c.cls_tokens() ? " (a CLS-token model has one token per frame)" : "";
  if (ctx.subset.empty() || static_cast<int>(ctx.subset.size()) > T) {
    return absl::InvalidArgumentError(
        absl::StrCat("subset: size ", ctx.subset.size(), " outside 1..", T, what));
  }
  for (size_t i = 0; i < ctx.subset.size(); ++i) {
    if (ctx.subset[i] < 0 || ctx.subset[i] >= T || (i > 0 && ctx.subset[i] <= ctx.subset[i - 1])) {
      return absl::InvalidArgumentError(
          absl::StrCat("subset: indices must be strictly increasing in [0, ", T, ")", what));
    }
  }
  if (p.num_candidates < 1) return absl::InvalidArgumentError("candidates: need at least one");
  if (p.horizon < 1) return absl::InvalidArgumentError("horizon: must be >= 1");
  if (!p.candidates || !p.costs) return absl::InvalidArgumentError("rollout problem: missing buffers");
  const int fsA = c.step_action_dim();
  for (int k = 0; k < p.num_candidates; ++k)
    for (int t = 0; t < p.horizon; ++t)
      for (int d = 0; d < fsA; ++d)
        if (!std::isfinite(p.candidates[(static_cast<int64_t>(k) * p.horizon + t) * fsA + d])) {
          return absl::InvalidArgumentError(
              absl::StrCat("candidates[", k, "][", t, "][", d, "]: not finite"));
        }
  return absl::OkStatus();
}

void RunRollouts(const WorldModel& model, std::span<const RolloutProblem> problems, RolloutScratch& scratch,
                 ComputePool& pool, RolloutStats* stats) {
  const io::ModelConfig& c = model.config();
  const int D = c.token_width(), num_hist = c.predictor.num_hist, pe = c.proprio.emb_dim;

  // Goal proprio embeddings, once per problem.
  scratch.goal_proprio_emb.resize(problems.size() * pe);
  for (size_t i = 0; i < problems.size(); ++i) {
    model.EmbedProprio(problems[i].context.goal_proprio, 1, scratch.goal_proprio_emb.data() + i * pe, pe);
  }

  std::vector<Item> all;
  for (size_t i = 0; i < problems.size(); ++i)
    for (int k = 0; k < problems[i].num_candidates; ++k)
      all.push_back({&problems[i], k, 0, 0, int64_t(i) * pe});

  const int threads = pool.num_threads();
  auto ring_rows_of = [&](const Item& it) -> int64_t {
    return int64_t{num_hist} * static_cast<int64_t>(it.problem->context.subset.size());
  };
  int64_t total_rows = 0;
  for (const Item& it : all) total_rows += ring_rows_of(it);
  // Whole items are split into equal chunks that run side by side, each single-threaded (a nested
  // ParallelFor runs inline): no thread waits for another between the ~100 small operators of a step.
  // Only fewer items than threads with large predictor calls split every operator across the pool.
  auto large_calls = [&] {
    for (const RolloutProblem& p : problems) {
      if (model.predictor().SampleFlops(num_hist, p.context.subset.size()) >= kSplitOperatorsMinFlops)
        return true;
    }
    return false;
  };
  const bool side_by_side = threads > 1 && (all.size() >= static_cast<size_t>(threads) || !large_calls());
  std::vector<std::pair<size_t, size_t>> chunks;
  std::vector<int64_t> chunk_rows;
  auto close_chunk = [&](size_t begin, size_t end, int64_t rows) {
    chunks.emplace_back(begin, end);
    chunk_rows.push_back(rows);
  };
  if (side_by_side) {
    // threads x waves chunks of about equal rows, each within the memory budget: item i goes to chunk
    // floor(rows before i x chunks / total rows).
    const int64_t waves = (total_rows + threads * kRolloutChunkRows - 1) / (threads * kRolloutChunkRows);
    const int64_t n_chunks = std::min<int64_t>(threads * waves, static_cast<int64_t>(all.size()));
    size_t begin = 0;
    int64_t before = 0, ring_rows = 0, current = 0;
    for (size_t i = 0; i < all.size(); ++i) {
      const int64_t target = before * n_chunks / total_rows;
      if (target != current && i > begin) {
        close_chunk(begin, i, ring_rows);
        begin = i;
        ring_rows = 0;
      }
      current = target;
      const int64_t r = ring_rows_of(all[i]);
      all[i].ring_offset = ring_rows * D;
      ring_rows += r;
      before += r;
    }
    close_chunk(begin, all.size(), ring_rows);
  } else {
    for (size_t begin = 0; begin < all.size();) {
      // A group of items whose rings fit the chunk budget.
      size_t end = begin;
      int64_t ring_rows = 0;
      while (end < all.size()) {
        const int64_t r = ring_rows_of(all[end]);
        if (end > begin && ring_rows + r > kRolloutChunkRows) break;
        all[end].ring_offset = ring_rows * D;
        ring_rows += r;
        ++end;
      }
      close_chunk(begin, end, ring_rows);
      begin = end;
    }
  }
  const float* goal_emb = scratch.goal_proprio_emb.data();
  if (!side_by_side || chunks.size() < 2) {
    // One chunk side by side is one chunk on the calling thread (a one-thread pool runs inline).
    ComputePool inline_pool(1);
    ComputePool& run_on = side_by_side ? inline_pool : pool;
    for (size_t k = 0; k < chunks.size(); ++k) {
      RunChunk(model, std::span<Item>(all.data() + chunks[k].first, chunks[k].second - chunks[k].first),
               chunk_rows[k], goal_emb, scratch, run_on, stats);
    }
    return;
  }
  // Worker w owns scratch.workers[w] and takes chunks in order from a shared counter; results do not depend
  // on which worker ran a chunk.
  if (scratch.workers.size() < static_cast<size_t>(threads)) scratch.workers.resize(threads);
  std::vector<RolloutStats> worker_stats(threads);
  std::atomic<size_t> next{0};
  pool.ParallelFor(threads, [&](int64_t w) {
    for (size_t k = next++; k < chunks.size(); k = next++) {
      RunChunk(model, std::span<Item>(all.data() + chunks[k].first, chunks[k].second - chunks[k].first),
               chunk_rows[k], goal_emb, scratch.workers[w], pool, stats ? &worker_stats[w] : nullptr);
    }
  });
  if (stats) {
    // Chunks of one wave (threads consecutive chunks) run concurrently, as parts of one batched call per
    // step: count each step of a wave once, whichever worker happened to run which chunk.
    for (size_t w0 = 0; w0 < chunks.size(); w0 += threads) {
      int steps = 0;
      for (size_t k = w0; k < std::min(chunks.size(), w0 + threads); ++k) {
        for (size_t i = chunks[k].first; i < chunks[k].second; ++i)
          steps = std::max(steps, all[i].problem->horizon);
      }
      stats->predictor_calls += steps;
    }
    for (const RolloutStats& ws : worker_stats) {
      stats->samples += ws.samples;
      stats->tokens += ws.tokens;
      stats->times += ws.times;
    }
  }
}

}  // namespace sparseplan
