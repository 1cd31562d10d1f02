// ServerMetrics: the server's Prometheus series, kept in one prometheus-cpp registry and rendered in
// the text exposition format.
//
// Per-request series are fed from RpcRecords (server/call_record.h: the services' and the gateway's
// observer), labelled with the transport that served them. Batch sizes are observed exactly, once per
// engine call (the batcher's engine-call observer); the other engine series come from periodic samples
// of the batcher's lifetime counters, each sample turning the deltas since the previous one into
// counter increments.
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
// What sparseplan_build_info{version,revision,cpu} reports (a gauge fixed at 1).
struct BuildInfo {
  std::string version = "unknown";   // the project version ("0.1.0")
  std::string revision = "unknown";  // git describe of the build
  std::string cpu;                   // instruction sets the engine was compiled for ("avx512f,fma")
};

class ServerMetrics {
 public:
  explicit ServerMetrics(const BuildInfo& build = {});

  // One finished RPC or HTTP call, or one answered Stream observation (method "Stream.Observe"), served
  // by `transport` ("grpc" or "http"): sparseplan_requests_total{method,code,transport},
  // sparseplan_request_seconds{method,transport}; for calls that imagined, sparseplan_queue_seconds,
  // sparseplan_imagine_seconds and sparseplan_drop_ratio; for calls that encoded frames,
  // sparseplan_encode_seconds (each by transport).
  void RecordRpc(const RpcRecord& record, const std::string& transport);

  // One engine call of `jobs` job slices and `rows` ring rows: sparseplan_batch_jobs and
  // sparseplan_batch_rows, observed exactly. The batcher's engine_call_observer.
  void ObserveEngineCall(int jobs, int64_t rows);

  // Folds in the batcher's lifetime counters (monotonic; a sample older than the last one adds
  // nothing: engine calls, tokens, expired, cancelled, dropped and rejected work) and sets the gauges.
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
  prometheus::Family<prometheus::Histogram>& queue_seconds_;
  prometheus::Family<prometheus::Histogram>& imagine_seconds_;
  prometheus::Family<prometheus::Histogram>& encode_seconds_;
  prometheus::Family<prometheus::Histogram>& drop_ratio_;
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
