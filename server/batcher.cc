#include "server/batcher.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>

#include "absl/strings/str_cat.h"
#include "server/status_mapping.h"

namespace sparseplan::server {

Batcher::Batcher(const BatcherOptions& options, ComputePool& pool) : options_(options), pool_(pool) {
  thread_ = std::thread([this] { Loop(); });
}

Batcher::~Batcher() { Shutdown(); }

void Batcher::Shutdown() {
  {
    absl::MutexLock lock(&mu_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
  }
  cv_.SignalAll();
  if (thread_.joinable()) thread_.join();
}

RolloutProblem Batcher::Queued::Problem() const {
  RolloutProblem p = state->job.problem;
  const int Da = state->job.model->model->step_action_dim();
  p.num_candidates = count;
  p.candidates += static_cast<int64_t>(first) * p.horizon * Da;
  p.costs += first;
  return p;  // final_tokens: jobs that want them are never split (see Schedule)
}

absl::Status Batcher::Schedule(RolloutJob job) {
  const RolloutContext& ctx = job.problem.context;
  const int num_hist = job.model->model->config().predictor.num_hist;
  const int K = job.problem.num_candidates;
  const int S = static_cast<int>(ctx.subset.size());
  const CostModel& cost = *job.model->cost;  // outlives the move below (state holds the model)
  const RolloutShape shape{K, job.problem.horizon, S, ctx.history_frames};
  // Raw predicted seconds of `count` of the job's candidates as one engine call.
  auto raw_of = [&cost, shape](int count) {
    RolloutShape s = shape;
    s.candidates = count;
    return cost.RawPredictSeconds(s);
  };
  const double raw = raw_of(K);
  const double correction = cost.correction();
  // A job splits only when its mean prediction exceeds max_chunk_seconds (smaller jobs stay whole and
  // batch with others), into equal slices of its candidates, at least one per compute thread (RunRollouts
  // runs a call's candidates side by side on the pool), each taking at most about max_chunk_seconds in 99
  // of 100 calls: a slice's own prediction (each chunk is one engine call and pays its fixed cost, so not a
  // share of the job's) times the cost model's high-percentile correction must fit.
  int chunks = 1;
  if (options_.max_chunk_seconds > 0 && job.problem.final_tokens == nullptr &&
      raw * correction > options_.max_chunk_seconds) {
    const int most = std::max(1, K / std::max(1, pool_.num_threads()));
    const double tail = cost.chunk_correction();
    chunks = static_cast<int>(
        std::clamp(std::ceil(raw * tail / options_.max_chunk_seconds), 1.0, static_cast<double>(most)));
    // The largest slice has ceil(K / chunks) candidates.
    while (chunks < most && raw_of((K + chunks - 1) / chunks) * tail > options_.max_chunk_seconds) ++chunks;
  }
  const bool fulfils = job.fulfils_expectation;
  const bool continuation = job.continuation;
  auto state = std::make_shared<JobState>();
  state->job = std::move(job);
  state->chunks = state->chunks_left = chunks;
  {
    absl::MutexLock lock(&mu_);
    if (stopping_) return absl::UnavailableError("server is shutting down");
    if (queued_ >= options_.max_queued_jobs && !continuation) {
      ++counters_.jobs_rejected;
      absl::Status st = absl::ResourceExhaustedError(
          absl::StrCat("planner queue is full (", queued_, " jobs); retry later"));
      // Suggest waiting roughly for the queue to drain by half.
      SetRetryAfterMs(st, std::clamp<int64_t>(static_cast<int64_t>(queued_seconds_ * 500), 10, 10000));
      return st;
    }
    state->enqueued = absl::Now();
    auto [it, inserted] = by_client_.try_emplace(state->job.client_id);
    for (int c = 0; c < chunks; ++c) {
      Queued q;
      q.state = state;
      q.first = static_cast<int>(static_cast<int64_t>(K) * c / chunks);
      q.count = static_cast<int>(static_cast<int64_t>(K) * (c + 1) / chunks) - q.first;
      q.rows = static_cast<int64_t>(q.count) * num_hist * S;
      q.predicted_raw = chunks == 1 ? raw : raw_of(q.count);
      q.predicted_seconds = q.predicted_raw * correction;
      queued_rows_ += q.rows;
      queued_candidates_ += q.count;
      queued_seconds_ += q.predicted_seconds;
      ++state->queued_chunks;
      state->queued_seconds += q.predicted_seconds;
      it->second.queue.push_back(std::move(q));
    }
    if (fulfils) --expected_;
    ++queued_;
  }
  cv_.Signal();
  return absl::OkStatus();
}

void Batcher::Expect() {
  absl::MutexLock lock(&mu_);
  ++expected_;
}

void Batcher::Unexpect() {
  {
    absl::MutexLock lock(&mu_);
    --expected_;
  }
  cv_.Signal();  // a batch waiting for this job need not wait longer
}

int Batcher::queued_jobs() const {
  absl::MutexLock lock(&mu_);
  return queued_;
}

double Batcher::queued_seconds() const {
  absl::MutexLock lock(&mu_);
  return queued_seconds_;
}

double Batcher::PredictedCompletionSeconds(const std::string& client_id, double own_seconds) const {
  absl::MutexLock lock(&mu_);
  const absl::Time now = absl::Now();
  double total = own_seconds + std::max(0.0, absl::ToDoubleSeconds(in_flight_end_ - now));
  for (const auto& [client, c] : by_client_) {
    double queued = 0;
    // A job at a time (its chunks are contiguous); a job whose caller has gone is dropped, not run.
    for (size_t i = 0; i < c.queue.size(); i += c.queue[i].state->queued_chunks) {
      const JobState& s = *c.queue[i].state;
      if (now < s.job.deadline && !(s.job.cancelled && s.job.cancelled())) queued += s.queued_seconds;
    }
    total += client == client_id ? queued : std::min(queued, own_seconds);
  }
  return total;
}

Batcher::Counters Batcher::counters() const {
  absl::MutexLock lock(&mu_);
  return counters_;
}

void Batcher::Unqueue(const Queued& q) {
  --q.state->queued_chunks;
  q.state->queued_seconds -= q.predicted_seconds;
  queued_seconds_ -= q.predicted_seconds;
  queued_rows_ -= q.rows;
  queued_candidates_ -= q.count;
}

std::map<std::string, Batcher::ClientQueue>::iterator Batcher::NextClient(
    const std::function<bool(const std::string&, const Queued&)>& eligible) {
  auto best = by_client_.end();
  double best_tag = 0;
  for (auto it = by_client_.begin(); it != by_client_.end(); ++it) {
    if (it->second.queue.empty() || !eligible(it->first, it->second.queue.front())) continue;
    const double tag = std::max(virtual_time_, it->second.finish);
    // Ties (clients idle until now share the virtual time): the one waiting longest.
    if (best == by_client_.end() || tag < best_tag ||
        (tag == best_tag &&
         it->second.queue.front().state->enqueued < best->second.queue.front().state->enqueued)) {
      best = it;
      best_tag = tag;
    }
  }
  return best;
}

std::vector<Batcher::Queued> Batcher::TakeBatch() {
  std::vector<Queued> batch;
  auto take = [&](std::map<std::string, ClientQueue>::iterator it) {
    ClientQueue& c = it->second;
    const double start = std::max(virtual_time_, c.finish);
    if (batch.empty()) virtual_time_ = start;
    c.finish = start + c.queue.front().predicted_raw;
    Unqueue(c.queue.front());
    batch.push_back(std::move(c.queue.front()));
    c.queue.pop_front();
    // A job leaves the queue with its last chunk (chunks are taken in order; a whole job is one).
    if (batch.back().first + batch.back().count == batch.back().state->job.problem.num_candidates) --queued_;
  };
  auto leader = NextClient([](const std::string&, const Queued&) { return true; });
  if (leader == by_client_.end()) return batch;
  take(leader);
  // Whole jobs of the same model join, in fair order, while the rows fit and the call stays within a
  // chunk's predicted time (or the leader's own, if longer): every job of a call waits for the whole
  // call, so a call is kept as short as a chunk, and small jobs (which batching speeds up) still share.
  // Chunks of other jobs never join: a chunk is work that has been split so that it does not hold
  // others up.
  const HostedModel* model = batch.front().state->job.model.get();
  int64_t rows = batch.front().rows;
  double seconds = batch.front().predicted_seconds;
  const double longest = options_.max_chunk_seconds > 0 ? std::max(options_.max_chunk_seconds, seconds)
                                                        : std::numeric_limits<double>::infinity();
  // Only each client's head is ever considered, so a client whose head does not fit contributes no more
  // (FIFO within a client).
  while (options_.enabled) {
    auto next = NextClient([&](const std::string&, const Queued& q) {
      return q.whole() && q.state->job.model.get() == model && rows + q.rows <= options_.max_batch_rows &&
             seconds + q.predicted_seconds <= longest;
    });
    if (next == by_client_.end()) break;
    rows += next->second.queue.front().rows;
    seconds += next->second.queue.front().predicted_seconds;
    take(next);
  }
  // Forget clients with nothing queued whose finish tag the virtual time has passed.
  for (auto it = by_client_.begin(); it != by_client_.end();) {
    it =
        it->second.queue.empty() && it->second.finish <= virtual_time_ ? by_client_.erase(it) : std::next(it);
  }
  if (queued_ == 0) queued_seconds_ = 0;
  return batch;
}

int Batcher::DropQueuedChunks(const JobState* state) {
  int dropped = 0;
  auto it = by_client_.find(state->job.client_id);
  if (it == by_client_.end()) return 0;
  auto& queue = it->second.queue;
  for (auto q = queue.begin(); q != queue.end();) {
    if (q->state.get() == state) {
      Unqueue(*q);
      q = queue.erase(q);
      ++dropped;
    } else {
      ++q;
    }
  }
  if (dropped > 0) --queued_;  // its last chunk was still queued
  return dropped;
}

void Batcher::Loop() {
  for (;;) {
    std::vector<Queued> batch;
    {
      absl::MutexLock lock(&mu_);
      while (queued_ == 0 && !stopping_) cv_.Wait(&mu_);
      if (queued_ == 0 && stopping_) return;
      if (options_.enabled && !stopping_) {
        // Wait for company until the oldest job has waited max_queue_delay_us, a batch is full or there
        // is a candidate for every compute thread.
        absl::Time oldest = absl::InfiniteFuture();
        for (const auto& [client, c] : by_client_) {
          if (!c.queue.empty()) oldest = std::min(oldest, c.queue.front().state->enqueued);
        }
        const absl::Time until = oldest + absl::Microseconds(options_.max_queue_delay_us);
        while (!stopping_ && expected_ > 0 && absl::Now() < until && queued_rows_ < options_.max_batch_rows &&
               queued_candidates_ < pool_.num_threads()) {
          cv_.WaitWithDeadline(&mu_, until);
        }
      }
      batch = TakeBatch();
    }
    if (batch.empty()) continue;

    // Drop work nobody is waiting for before it reaches the engine, with the job's other chunks.
    std::vector<Queued> live;
    const absl::Time now = absl::Now();
    for (Queued& q : batch) {
      JobState& s = *q.state;
      absl::Status gone;
      // Deadline first: gRPC also reports a call whose deadline passed as cancelled.
      if (now >= s.job.deadline) {
        gone = absl::DeadlineExceededError(s.chunks_left == s.chunks
                                               ? "deadline expired while queued; no imagination was run"
                                               : "deadline expired during imagination; the rest was not run");
      } else if (s.job.cancelled && s.job.cancelled()) {
        gone = absl::CancelledError(s.chunks_left == s.chunks ? "request cancelled before imagination"
                                                              : "request cancelled during imagination");
      }
      if (gone.ok()) {
        live.push_back(std::move(q));
        continue;
      }
      int dropped = 0;
      {
        absl::MutexLock lock(&mu_);
        if (!q.whole() && q.first + q.count != s.job.problem.num_candidates) dropped = DropQueuedChunks(&s);
        (gone.code() == absl::StatusCode::kDeadlineExceeded ? counters_.jobs_expired
                                                            : counters_.jobs_cancelled)++;
        counters_.chunks_dropped += dropped;
      }
      JobReport report;
      report.queue_seconds = absl::ToDoubleSeconds(now - s.enqueued) - s.engine_seconds;
      report.engine_seconds = s.engine_seconds;
      report.chunks = s.chunks - s.chunks_left;
      s.job.done(gone, report);
    }
    if (live.empty()) continue;

    std::vector<RolloutProblem> problems;
    int64_t rows = 0;
    for (const Queued& q : live) {
      problems.push_back(q.Problem());
      rows += q.rows;
    }
    const WorldModel& model = *live.front().state->job.model->model;
    {
      double predicted = 0;
      for (const Queued& q : live) predicted += q.predicted_seconds;
      absl::MutexLock lock(&mu_);
      in_flight_end_ = absl::Now() + absl::Seconds(predicted);
    }
    RolloutStats stats;
    const auto t0 = std::chrono::steady_clock::now();
    // RunRollouts decides how the batch's candidates share the pool (side by side, or operators split).
    RunRollouts(model, problems, scratch_, pool_, &stats);
    const double engine = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    double raw_total = 0;
    for (const Queued& q : live) raw_total += q.predicted_raw;
    CostModel& cost = *live.front().state->job.model->cost;
    cost.Observe(raw_total, engine);
    if (std::any_of(live.begin(), live.end(), [](const Queued& q) { return !q.whole(); })) {
      cost.ObserveChunk(raw_total, engine);
    }
    std::vector<JobState*> finished;
    for (Queued& q : live) {
      JobState& s = *q.state;
      s.engine_seconds += engine;
      s.max_batch_jobs = std::max(s.max_batch_jobs, static_cast<int>(live.size()));
      s.max_batch_rows = std::max(s.max_batch_rows, rows);
      s.stats.predictor_calls += stats.predictor_calls;
      s.stats.samples += stats.samples;
      s.stats.tokens += stats.tokens;
      s.stats.times += stats.times;
      if (--s.chunks_left == 0) finished.push_back(&s);
    }
    {
      absl::MutexLock lock(&mu_);
      in_flight_end_ = absl::InfinitePast();
      ++counters_.engine_calls;
      counters_.chunks_run += static_cast<int64_t>(live.size());
      counters_.jobs_run += static_cast<int64_t>(finished.size());
      counters_.rows += rows;
      for (const JobState* s : finished) {
        if (s->job.expect_next) ++expected_;
      }
    }
    if (options_.engine_call_observer) options_.engine_call_observer(static_cast<int>(live.size()), rows);
    const absl::Time end = absl::Now();
    for (JobState* s : finished) {
      JobReport report;
      report.expectation_armed = s->job.expect_next;
      report.engine_seconds = s->engine_seconds;
      report.queue_seconds = std::max(0.0, absl::ToDoubleSeconds(end - s->enqueued) - s->engine_seconds);
      report.batch_jobs = s->max_batch_jobs;
      report.batch_rows = s->max_batch_rows;
      report.chunks = s->chunks;
      report.stats = s->stats;
      s->job.done(absl::OkStatus(), report);
    }
  }
}

}  // namespace sparseplan::server
