#include "server/batcher.h"

#include <algorithm>
#include <chrono>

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

absl::Status Batcher::Schedule(RolloutJob job) {
  const RolloutContext& ctx = job.problem.context;
  const int num_hist = job.model->model->config().predictor.num_hist;
  const int64_t rows = static_cast<int64_t>(job.problem.num_candidates) * num_hist * ctx.subset.size();
  const RolloutShape shape{job.problem.num_candidates, job.problem.horizon, static_cast<int>(ctx.subset.size()),
                           ctx.history_frames};
  const double raw = job.model->cost->RawPredictSeconds(shape);
  const double predicted = raw * job.model->cost->correction();
  const bool fulfils = job.fulfils_expectation;
  const int candidates = job.problem.num_candidates;
  {
    absl::MutexLock lock(&mu_);
    if (stopping_) return absl::UnavailableError("server is shutting down");
    if (queued_ >= options_.max_queued_jobs && !job.continuation) {
      ++counters_.jobs_rejected;
      absl::Status st = absl::ResourceExhaustedError(
          absl::StrCat("planner queue is full (", queued_, " jobs); retry later"));
      // Suggest waiting roughly for the queue to drain by half.
      SetRetryAfterMs(st, std::clamp<int64_t>(static_cast<int64_t>(queued_seconds_ * 500), 10, 10000));
      return st;
    }
    auto [it, inserted] = by_client_.try_emplace(job.client_id);
    if (it->second.empty()) rotation_.push_back(job.client_id);
    it->second.push_back(Queued{std::move(job), absl::Now(), rows, predicted, raw});
    if (fulfils) --expected_;
    ++queued_;
    queued_rows_ += rows;
    queued_candidates_ += candidates;
    queued_seconds_ += predicted;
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

Batcher::Counters Batcher::counters() const {
  absl::MutexLock lock(&mu_);
  return counters_;
}

std::vector<Batcher::Queued> Batcher::TakeBatch() {
  std::vector<Queued> batch;
  if (rotation_.empty()) return batch;
  // The model of the first client in rotation decides the batch; others join if they match.
  const HostedModel* model = by_client_[rotation_.front()].front().job.model.get();
  int64_t rows = 0;
  bool progress = true;
  while (progress) {
    progress = false;
    const size_t clients = rotation_.size();
    for (size_t i = 0; i < clients; ++i) {
      std::string client = rotation_.front();
      rotation_.pop_front();
      auto& q = by_client_[client];
      const bool fits = batch.empty() || rows + q.front().rows <= options_.max_batch_rows;
      if (q.front().job.model.get() == model && fits) {
        rows += q.front().rows;
        queued_seconds_ -= q.front().predicted_seconds;
        queued_rows_ -= q.front().rows;
        queued_candidates_ -= q.front().job.problem.num_candidates;
        batch.push_back(std::move(q.front()));
        q.pop_front();
        --queued_;
        progress = true;
      }
      if (q.empty()) {
        by_client_.erase(client);
      } else {
        rotation_.push_back(client);
      }
      if (!options_.enabled && !batch.empty()) return batch;
    }
    if (rows >= options_.max_batch_rows) break;
  }
  if (queued_ == 0) queued_seconds_ = 0;
  return batch;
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
        for (const auto& [client, q] : by_client_) oldest = std::min(oldest, q.front().enqueued);
        const absl::Time until = oldest + absl::Microseconds(options_.max_queue_delay_us);
        while (!stopping_ && expected_ > 0 && absl::Now() < until && queued_rows_ < options_.max_batch_rows &&
               queued_candidates_ < pool_.num_threads()) {
          cv_.WaitWithDeadline(&mu_, until);
        }
      }
      batch = TakeBatch();
    }
    if (batch.empty()) continue;

    // Drop work nobody is waiting for before it reaches the engine.
    std::vector<Queued> live;
    const absl::Time now = absl::Now();
    int64_t expired = 0, cancelled = 0;
    for (Queued& q : batch) {
      JobReport report;
      report.queue_seconds = absl::ToDoubleSeconds(now - q.enqueued);
      // Deadline first: gRPC also reports a call whose deadline passed as cancelled.
      if (now >= q.job.deadline) {
        ++expired;
        q.job.done(absl::DeadlineExceededError("deadline expired while queued; no imagination was run"), report);
      } else if (q.job.cancelled && q.job.cancelled()) {
        ++cancelled;
        q.job.done(absl::CancelledError("request cancelled before imagination"), report);
      } else {
        live.push_back(std::move(q));
      }
    }
    {
      absl::MutexLock lock(&mu_);
      counters_.jobs_expired += expired;
      counters_.jobs_cancelled += cancelled;
    }
    if (live.empty()) continue;

    std::vector<RolloutProblem> problems;
    int64_t rows = 0;
    for (const Queued& q : live) {
      problems.push_back(q.job.problem);
      rows += q.rows;
    }
    const WorldModel& model = *live.front().job.model->model;
    RolloutStats stats;
    const auto t0 = std::chrono::steady_clock::now();
    const absl::Time start = absl::Now();
    // RunRollouts decides how the batch's candidates share the pool (side by side, or operators split).
    RunRollouts(model, problems, scratch_, pool_, &stats);
    const double engine = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    double raw_total = 0;
    for (const Queued& q : live) raw_total += q.predicted_raw;
    live.front().job.model->cost->Observe(raw_total, engine);
    {
      absl::MutexLock lock(&mu_);
      ++counters_.engine_calls;
      counters_.jobs_run += static_cast<int64_t>(live.size());
      counters_.rows += rows;
      for (const Queued& q : live) {
        if (q.job.expect_next) ++expected_;
      }
    }
    for (Queued& q : live) {
      JobReport report;
      report.expectation_armed = q.job.expect_next;
      report.queue_seconds = absl::ToDoubleSeconds(start - q.enqueued);
      report.engine_seconds = engine;
      report.batch_jobs = static_cast<int>(live.size());
      report.batch_rows = rows;
      report.stats = stats;
      q.job.done(absl::OkStatus(), report);
    }
  }
}

}  // namespace sparseplan::server
