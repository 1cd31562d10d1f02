// Batcher: continuous batching of rollout work from every request and session onto the engine.
//
// A job is one unit of imagination: one ranking pass, or one CEM iteration of one request. A job the
// cost model predicts to take longer than max_chunk_seconds runs as chunks (equal slices of its
// candidates, each one engine call), so that no engine call of one job holds the others for long, and
// a job whose caller has gone (deadline, cancellation) stops within one chunk: its queued chunks are
// dropped. Whole jobs (not chunks) of the same model are packed into one RunRollouts call (so
// candidates of many robots share each predictor batch), up to max_batch_rows and about
// max_chunk_seconds of predicted time (every job of a call waits for all of it), waiting at most
// max_queue_delay_us for company.
//
// Fairness: clients (session ids, or peers) are served by start-time fair queueing on predicted engine
// time, not by arrival: each client's next piece of work is tagged max(virtual time, the client's last
// finish tag) and the smallest tag runs next, so a client with a 1024-candidate job gets its chunks
// between other clients' requests instead of ahead of them. A light request waits at most for the engine
// call in flight (about one chunk) plus its own.
//
// A small explicit state machine behind a narrow interface: Schedule never blocks and refuses work
// when the queue is full; expired or cancelled jobs are completed without reaching the engine.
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
  bool enabled = true;             // false: every job runs alone (the comparison baseline)
  int64_t max_batch_rows = 32768;  // ring rows (K * num_hist * S summed over jobs) per engine call
  // How long the oldest job waits for others to join its batch. The batcher waits only while a job is
  // expected (Expect) and the queue holds fewer candidates than the pool has threads: with none expected
  // nothing can join but brand-new requests, and once every thread has a candidate of its own
  // (RunRollouts then runs them side by side) a bigger batch is no faster per job, only later.
  int64_t max_queue_delay_us = 1000;
  int max_queued_jobs = 512;  // admission bound; beyond it Schedule returns RESOURCE_EXHAUSTED
  // Jobs predicted (by the model's cost model) to take longer run as chunks of at most about this
  // engine time in 99 of 100 calls (sized by the cost model's 99th-percentile correction, not its mean):
  // the bound on how long one engine call can delay others and on how late a cancellation takes effect.
  double max_chunk_seconds = 0.05;
  // Optional: called after every engine call with its job slices (a whole job counts one) and ring rows,
  // on the engine thread, outside the batcher's lock. Must be fast and must not call into the batcher.
  std::function<void(int jobs, int64_t rows)> engine_call_observer;
};

// What happened to a job, reported to its completion callback.
struct JobReport {
  double queue_seconds = 0;        // from Schedule to completion, less engine_seconds
  double engine_seconds = 0;       // the engine calls it was part of (one per chunk)
  int batch_jobs = 1;              // jobs in the largest of those calls
  int64_t batch_rows = 0;          // ring rows in the largest of those calls
  int chunks = 1;                  // engine calls the job ran as
  RolloutStats stats;              // summed over those calls (whole calls, other jobs' candidates included)
  bool expectation_armed = false;  // expect_next took effect: the submitter now holds one expectation
};

struct RolloutJob {
  std::shared_ptr<const HostedModel> model;
  RolloutProblem problem;  // buffers owned by the submitter; valid until `done` has run
  std::string client_id;   // fairness key: session id or peer
  absl::Time deadline = absl::InfiniteFuture();
  std::function<bool()> cancelled;  // optional; polled before each chunk's compute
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
  // Predicted seconds before a new job of `own_seconds` from `client_id` completes, queueing included:
  // under fair queueing every other client gets about as much engine time as the job needs before it
  // is done (or what it has queued, if less), so wait = the rest of the engine call in flight + the sum
  // over other clients of min(queued, own) + the client's own queued work, plus own_seconds.
  double PredictedCompletionSeconds(const std::string& client_id, double own_seconds) const;
  const BatcherOptions& options() const { return options_; }

  // Lifetime counters for metrics.
  struct Counters {
    int64_t engine_calls = 0, jobs_run = 0, jobs_expired = 0, jobs_cancelled = 0, jobs_rejected = 0, rows = 0;
    int64_t chunks_run = 0;      // engine calls' worth of job slices (a whole job counts one)
    int64_t chunks_dropped = 0;  // queued chunks of jobs that expired or were cancelled meanwhile
  };
  Counters counters() const;

 private:
  // A scheduled job, shared by its chunks.
  struct JobState {
    RolloutJob job;
    absl::Time enqueued;
    int chunks = 1;             // total
    int chunks_left = 1;        // not yet run
    int queued_chunks = 0;      // in its client's queue (contiguous there), with their predicted seconds;
    double queued_seconds = 0;  // under mu_
    double engine_seconds = 0;
    int max_batch_jobs = 0;
    int64_t max_batch_rows = 0;
    RolloutStats stats;
  };
  // One chunk in a client's queue: candidates [first, first + count) of its job.
  struct Queued {
    std::shared_ptr<JobState> state;
    int first = 0, count = 0;
    int64_t rows = 0;
    double predicted_seconds = 0;  // corrected by the cost model's online factor
    double predicted_raw = 0;
    bool whole() const { return state->chunks == 1; }
    RolloutProblem Problem() const;  // the job's problem narrowed to this chunk
  };
  struct ClientQueue {
    std::deque<Queued> queue;
    double finish = 0;  // fair-queueing finish tag of the client's last taken chunk
  };
  void Loop();
  // Takes the next batch under mu_ (fair across clients); empty when shutting down with nothing left.
  std::vector<Queued> TakeBatch() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // The client whose head chunk has the smallest start tag among those `eligible` accepts; end() if none.
  std::map<std::string, ClientQueue>::iterator NextClient(
      const std::function<bool(const std::string&, const Queued&)>& eligible)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Removes the queued chunks of `state` (its caller has gone); returns how many.
  int DropQueuedChunks(const JobState* state) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Unqueue(const Queued& q) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const BatcherOptions options_;
  ComputePool& pool_;
  mutable absl::Mutex mu_;
  absl::CondVar cv_;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  // Per-client FIFO queues of chunks with their fair-queueing tags. A client stays while it has work
  // or a finish tag ahead of the virtual time (so a heavy client that pauses between CEM iterations
  // does not come back with a clean slate).
  std::map<std::string, ClientQueue> by_client_ ABSL_GUARDED_BY(mu_);
  double virtual_time_ ABSL_GUARDED_BY(mu_) = 0;  // start tag of the last batch's leader
  absl::Time in_flight_end_ ABSL_GUARDED_BY(mu_) = absl::InfinitePast();  // predicted end of the running call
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
