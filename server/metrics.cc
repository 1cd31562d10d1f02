#include "server/metrics.h"

#include <algorithm>
#include <vector>

#include "absl/status/status.h"
#include "prometheus/text_serializer.h"

namespace sparseplan::server {
namespace {

using prometheus::BuildCounter;
using prometheus::BuildGauge;
using prometheus::BuildHistogram;
using prometheus::Histogram;

// Latency buckets in seconds, 100 us to 60 s.
const Histogram::BucketBoundaries& LatencyBuckets() {
  static const auto* buckets = new Histogram::BucketBoundaries{
      1e-4, 2.5e-4, 5e-4, 1e-3, 2.5e-3, 5e-3, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60};
  return *buckets;
}

// Drop ratios cluster on tenths (0, 0.1, 0.25, 0.5, ...): bucket bounds sit between them.
const Histogram::BucketBoundaries& DropRatioBuckets() {
  static const auto* buckets =
      new Histogram::BucketBoundaries{0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95};
  return *buckets;
}

const Histogram::BucketBoundaries& BatchJobBuckets() {
  static const auto* buckets =
      new Histogram::BucketBoundaries{1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 128, 256};
  return *buckets;
}

// Ring rows per engine call: 2^6 .. 2^18 (the default max_batch_rows is 2^15).
const Histogram::BucketBoundaries& BatchRowBuckets() {
  static const auto* buckets = [] {
    auto* b = new Histogram::BucketBoundaries;
    for (double v = 64; v <= (1 << 18); v *= 2) b->push_back(v);
    return b;
  }();
  return *buckets;
}

}  // namespace

ServerMetrics::ServerMetrics(const BuildInfo& build)
    : registry_(std::make_shared<prometheus::Registry>()),
      requests_(BuildCounter()
                    .Name("sparseplan_requests_total")
                    .Help("Finished calls by method and status code (gRPC and HTTP)")
                    .Register(*registry_)),
      request_seconds_(BuildHistogram()
                           .Name("sparseplan_request_seconds")
                           .Help("End-to-end call time by method (Stream: the whole stream)")
                           .Register(*registry_)),
      queue_seconds_(BuildHistogram()
                         .Name("sparseplan_queue_seconds")
                         .Help("Time a Rank/Plan call or a Stream observation waited in the batcher queue")
                         .Register(*registry_)),
      imagine_seconds_(
          BuildHistogram()
              .Name("sparseplan_imagine_seconds")
              .Help("Engine time of a Rank/Plan call or a Stream observation (rollouts and costs)")
              .Register(*registry_)),
      encode_seconds_(
          BuildHistogram()
              .Name("sparseplan_encode_seconds")
              .Help("Encoder time of a call's frames (Rank/Plan: history and goal; Stream: the observation)")
              .Register(*registry_)),
      drop_ratio_(BuildHistogram()
                      .Name("sparseplan_drop_ratio")
                      .Help("Fraction of patch tokens dropped by a Rank/Plan call or a Stream observation")
                      .Register(*registry_)),
      batch_jobs_(BuildHistogram()
                      .Name("sparseplan_batch_jobs")
                      .Help("Job slices per engine call (a whole job counts one)")
                      .Register(*registry_)
                      .Add({}, BatchJobBuckets())),
      batch_rows_(BuildHistogram()
                      .Name("sparseplan_batch_rows")
                      .Help("Ring rows (candidates x history x tokens) per engine call")
                      .Register(*registry_)
                      .Add({}, BatchRowBuckets())),
      tokens_(BuildCounter()
                  .Name("sparseplan_tokens_total")
                  .Help("Token rows processed by the engine")
                  .Register(*registry_)
                  .Add({})),
      engine_calls_(BuildCounter()
                        .Name("sparseplan_engine_calls_total")
                        .Help("Batched engine (RunRollouts) calls")
                        .Register(*registry_)
                        .Add({})),
      jobs_expired_(
          BuildCounter()
              .Name("sparseplan_jobs_expired_total")
              .Help(
                  "Jobs whose deadline passed while queued or between their chunks (the rest never computed)")
              .Register(*registry_)
              .Add({})),
      jobs_cancelled_(
          BuildCounter()
              .Name("sparseplan_jobs_cancelled_total")
              .Help("Jobs cancelled while queued or between their chunks (the rest never computed)")
              .Register(*registry_)
              .Add({})),
      chunks_dropped_(BuildCounter()
                          .Name("sparseplan_chunks_dropped_total")
                          .Help("Queued chunks of expired or cancelled jobs dropped without compute")
                          .Register(*registry_)
                          .Add({})),
      jobs_rejected_(BuildCounter()
                         .Name("sparseplan_jobs_rejected_total")
                         .Help("Jobs refused at admission (queue full or shutting down)")
                         .Register(*registry_)
                         .Add({})),
      active_sessions_(BuildGauge()
                           .Name("sparseplan_active_sessions")
                           .Help("Stream sessions held in the session store")
                           .Register(*registry_)
                           .Add({})),
      queue_depth_(BuildGauge()
                       .Name("sparseplan_queue_depth")
                       .Help("Jobs waiting in the batcher")
                       .Register(*registry_)
                       .Add({})),
      goal_cache_hits_(BuildCounter()
                           .Name("sparseplan_goal_cache_hits_total")
                           .Help("Rank/Plan calls with a session id whose goal encoding was reused")
                           .Register(*registry_)
                           .Add({})),
      goal_cache_misses_(BuildCounter()
                             .Name("sparseplan_goal_cache_misses_total")
                             .Help("Rank/Plan calls with a session id whose goal was (re-)encoded")
                             .Register(*registry_)
                             .Add({})),
      goal_cache_entries_(BuildGauge()
                              .Name("sparseplan_goal_cache_entries")
                              .Help("Cached goal encodings (session, model, version)")
                              .Register(*registry_)
                              .Add({})) {
  BuildGauge()
      .Name("sparseplan_build_info")
      .Help("The server's version, git revision and the instruction sets its engine was compiled for")
      .Register(*registry_)
      .Add({{"version", build.version}, {"revision", build.revision}, {"cpu", build.cpu}})
      .Set(1);
}

void ServerMetrics::RecordRpc(const RpcRecord& r, const std::string& transport) {
  const std::string method = r.method;
  requests_.Add({{"method", method}, {"code", absl::StatusCodeToString(r.code)}, {"transport", transport}})
      .Increment();
  request_seconds_.Add({{"method", method}, {"transport", transport}}, LatencyBuckets())
      .Observe(r.total_ms * 1e-3);
  const prometheus::Labels by_transport = {{"transport", transport}};
  // Only calls that reached the engine report imagination time.
  if (r.imagine_ms > 0) {
    queue_seconds_.Add(by_transport, LatencyBuckets()).Observe(r.queue_ms * 1e-3);
    imagine_seconds_.Add(by_transport, LatencyBuckets()).Observe(r.imagine_ms * 1e-3);
  }
  if (r.drop_ratio >= 0) drop_ratio_.Add(by_transport, DropRatioBuckets()).Observe(r.drop_ratio);
  if (r.encode_ms > 0) encode_seconds_.Add(by_transport, LatencyBuckets()).Observe(r.encode_ms * 1e-3);
}

void ServerMetrics::ObserveEngineCall(int jobs, int64_t rows) {
  batch_jobs_.Observe(jobs);
  batch_rows_.Observe(static_cast<double>(rows));
}

void ServerMetrics::Sample(const Batcher::Counters& c, int queued_jobs, int active_sessions) {
  absl::MutexLock lock(&sample_mu_);
  queue_depth_.Set(queued_jobs);
  active_sessions_.Set(active_sessions);
  auto delta = [](int64_t now, int64_t& last) {
    const int64_t d = std::max<int64_t>(0, now - last);
    last = std::max(last, now);
    return static_cast<double>(d);
  };
  engine_calls_.Increment(delta(c.engine_calls, last_.engine_calls));
  tokens_.Increment(delta(c.rows, last_.rows));
  jobs_expired_.Increment(delta(c.jobs_expired, last_.jobs_expired));
  jobs_cancelled_.Increment(delta(c.jobs_cancelled, last_.jobs_cancelled));
  chunks_dropped_.Increment(delta(c.chunks_dropped, last_.chunks_dropped));
  jobs_rejected_.Increment(delta(c.jobs_rejected, last_.jobs_rejected));
}

void ServerMetrics::SampleGoalCache(const GoalCache::Counters& c) {
  absl::MutexLock lock(&sample_mu_);
  goal_cache_entries_.Set(c.entries);
  auto delta = [](int64_t now, int64_t& last) {
    const int64_t d = std::max<int64_t>(0, now - last);
    last = std::max(last, now);
    return static_cast<double>(d);
  };
  goal_cache_hits_.Increment(delta(c.hits, last_goal_cache_.hits));
  goal_cache_misses_.Increment(delta(c.misses, last_goal_cache_.misses));
}

std::string ServerMetrics::Text() const {
  return prometheus::TextSerializer().Serialize(registry_->Collect());
}

}  // namespace sparseplan::server
