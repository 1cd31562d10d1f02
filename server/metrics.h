// ServerMetrics: the server's Prometheus series, kept in one prometheus-cpp registry and rendered in
// the text exposition format.
//
// Per-request series are fed from RpcRecords (server/call_record.h: the services' and the gateway's
// observer). Engine
// series are fed from periodic samples of the batcher's lifetime counters: each sample turns the
// counter deltas since the previous one into counter increments and into batch-size observations.
#ifndef SPARSEPLAN_SERVER_METRICS_H_
#define SPARSEPLAN_SERVER_METRICS_H_

#include <memory>
#include <string>

#include "absl/synchronization/mutex.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "server/batcher.h"
#include "server/call_record.h"
#include "server/goal_cache.h"

namespace sparseplan::server {

// Thread-safe.
class ServerMetrics {
 public:
  ServerMetrics();

  // One finished RPC or HTTP call, or one answered Stream observation (method "Stream.Observe"):
  // sparseplan_requests_total{method,code}, sparseplan_request_seconds{method}; for calls that imagined,
  // sparseplan_queue_seconds, sparseplan_imagine_seconds and sparseplan_drop_ratio; for calls that
  // encoded frames, sparseplan_encode_seconds.
  void RecordRpc(const RpcRecord& record);

  // Folds in the batcher's lifetime counters (monotonic; a sample older than the last one adds
  // nothing) and sets the gauges. When several engine calls happened since the last sample, their
  // batch sizes are observed at the mean size of the interval, so _sum and _count are exact and the
  // buckets are as fine as the sampling period.
  void Sample(const Batcher::Counters& counters, int queued_jobs, int active_sessions);
  // Folds in the goal cache's lifetime counters (sparseplan_goal_cache_{hits,misses}_total) and its
  // size (sparseplan_goal_cache_entries).
  void SampleGoalCache(const GoalCache::Counters& counters);

  // Every series in the Prometheus text format (version 0.0.4).
  std::string Text() const;

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  prometheus::Family<prometheus::Counter>& requests_;
  prometheus::Family<prometheus::Histogram>& request_seconds_;
  prometheus::Histogram& queue_seconds_;
  prometheus::Histogram& imagine_seconds_;
  prometheus::Histogram& encode_seconds_;
  prometheus::Histogram& drop_ratio_;
  prometheus::Histogram& batch_jobs_;
  prometheus::Histogram& batch_rows_;
  prometheus::Counter& tokens_;
  prometheus::Counter& engine_calls_;
  prometheus::Counter& jobs_expired_;
  prometheus::Counter& jobs_cancelled_;
  prometheus::Counter& chunks_dropped_;
  prometheus::Counter& jobs_rejected_;
  prometheus::Gauge& active_sessions_;
  prometheus::Gauge& queue_depth_;
  prometheus::Counter& goal_cache_hits_;
  prometheus::Counter& goal_cache_misses_;
  prometheus::Gauge& goal_cache_entries_;

  absl::Mutex sample_mu_;
  Batcher::Counters last_ ABSL_GUARDED_BY(sample_mu_);
  GoalCache::Counters last_goal_cache_ ABSL_GUARDED_BY(sample_mu_);
};

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_METRICS_H_
