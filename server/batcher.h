// Batcher: continuous batching of rollout work from every request and session onto the engine.
//
// A job is one unit of imagination: one ranking pass, or one CEM iteration of one request. Jobs for the
// same model are packed into one RunRollouts call (so candidates of many robots share each predictor
// batch), up to max_batch_rows, waiting at most max_queue_delay_us for company. A small explicit
// state machine behind a narrow interface: Schedule never blocks and refuses work when the queue is
// full; expired or cancelled jobs are completed without reaching the engine; clients are served round
// robin so one robot cannot starve the others.
#ifndef SPARSEPLAN_SERVER_BATCHER_H_
#define SPARSEPLAN_SERVER_BATCHER_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "core/model/rollout.h"
#include "server/model_repository.h"

namespace sparseplan::server {

struct BatcherOptions {
  bool enabled = true;                // false: every job runs alone (the comparison baseline)
  int64_t max_batch_rows = 32768;     // ring rows (K * num_hist * S summed over jobs) per engine call
  // How long the oldest job waits for others to join its batch. The batcher waits only while a job is
  // expected (Expect) and the queue holds fewer candidates than the pool has threads: with none expected
  // nothing can join but brand-new requests, and once every thread has a candidate of its own
  // (RunRollouts then runs them side by side) a bigger batch is no faster per job, only later.
  int64_t max_queue_delay_us = 1000;
  int max_queued_jobs = 512;          // admission bound; beyond it Schedule returns RESOURCE_EXHAUSTED
};

// What happened to a job, reported to its completion callback.
struct JobReport {
  double queue_seconds = 0;    // from Schedule to the start of its engine call
  double engine_seconds = 0;   // the engine call it was part of
  int batch_jobs = 1;          // jobs in that call
  int64_t batch_rows = 0;      // ring rows in that call
  RolloutStats stats;          // of the whole call
  bool expectation_armed = false;  // expect_next took effect: the submitter now holds one expectation
};

struct RolloutJob {
  std::shared_ptr<const HostedModel> model;
  RolloutProblem problem;  // buffers owned by the submitter; valid until `done` has run
  std::string client_id;   // fairness key: session id or peer
  absl::Time deadline = absl::InfiniteFuture();
  std::function<bool()> cancelled;  // optional; polled before compute
  // A later job of a request whose first job was admitted (e.g. CEM iteration >= 1): never refused for
  // queue length, so admitted requests complete; the bound then only holds back new requests.
  bool continuation = false;
  // This job fulfils one Expect() of its submitter (counted down when it is queued).
  bool fulfils_expectation = false;
  // The submitter schedules another job as soon as this one completes (the next CEM iteration): when
  // it completes OK, one expectation is counted up before `done` runs (JobReport::expectation_armed),
  // so a batch starting meanwhile waits for it.
  bool expect_next = false;
  // Called exactly once, on the batcher thread, with OK, DEADLINE_EXCEEDED, CANCELLED or UNAVAILABLE.
  std::function<void(const absl::Status&, const JobReport&)> done;
};

// Thread-safe. One engine thread drives the compute pool.
class Batcher {
 public:
  Batcher(const BatcherOptions& options, ComputePool& pool);
  ~Batcher();  // Shutdown()

  // Queues a job. RESOURCE_EXHAUSTED (with a retry hint) when the queue is full and the job is not a
  // continuation, UNAVAILABLE after Shutdown. Never blocks on compute.
  absl::Status Schedule(RolloutJob job);

  // A job will be scheduled soon (a request is decoding and encoding its inputs): batches wait for
  // company (up to max_queue_delay_us) only while some expected job has not arrived. Each Expect is
  // matched by one Schedule of a job with fulfils_expectation, or by one Unexpect.
  void Expect();
  void Unexpect();

  // Stops accepting jobs, finishes the queued ones, joins the engine thread.
  void Shutdown();

  int queued_jobs() const;
  // Predicted engine seconds of the queued work (from each model's cost model).
  double queued_seconds() const;
  const BatcherOptions& options() const { return options_; }

  // Lifetime counters for metrics.
  struct Counters {
    int64_t engine_calls = 0, jobs_run = 0, jobs_expired = 0, jobs_cancelled = 0, jobs_rejected = 0, rows = 0;
  };
  Counters counters() const;

 private:
  struct Queued {
    RolloutJob job;
    absl::Time enqueued;
    int64_t rows;
    double predicted_seconds;
    double predicted_raw;
  };
  void Loop();
  // Takes the next batch under mu_ (fair across clients); empty when shutting down with nothing left.
  std::vector<Queued> TakeBatch() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const BatcherOptions options_;
  ComputePool& pool_;
  mutable absl::Mutex mu_;
  absl::CondVar cv_;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  // Per-client FIFO queues and the round-robin order of clients with work.
  std::map<std::string, std::deque<Queued>> by_client_ ABSL_GUARDED_BY(mu_);
  std::deque<std::string> rotation_ ABSL_GUARDED_BY(mu_);
  int queued_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t queued_rows_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t queued_candidates_ ABSL_GUARDED_BY(mu_) = 0;
  int expected_ ABSL_GUARDED_BY(mu_) = 0;
  double queued_seconds_ ABSL_GUARDED_BY(mu_) = 0;
  Counters counters_ ABSL_GUARDED_BY(mu_);
  RolloutScratch scratch_;  // engine thread only
  std::thread thread_;
};

// One Batcher::Expect held by a request from its arrival until its next job is queued, and again
// between CEM iterations (RolloutJob::expect_next); released when the request ends. Request thread only.
class ExpectedJob {
 public:
  explicit ExpectedJob(Batcher& batcher) : batcher_(batcher) { batcher_.Expect(); }
  ~ExpectedJob() {
    if (armed_) batcher_.Unexpect();
  }
  ExpectedJob(const ExpectedJob&) = delete;
  ExpectedJob& operator=(const ExpectedJob&) = delete;
  bool armed() const { return armed_; }
  void set_armed(bool armed) { armed_ = armed; }

 private:
  Batcher& batcher_;
  bool armed_ = true;
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_BATCHER_H_
