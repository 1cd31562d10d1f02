// ServerMetrics in process: per-call series from RpcRecords, batch sizes per engine call, the other
// engine series from counter samples.
#include "server/metrics.h"

#include <string>

#include "absl/strings/numbers.h"
#include "gtest/gtest.h"

namespace sparseplan::server {
namespace {

// The value of `series` (exactly as exposed, labels included), or -1 when absent.
double SampleValue(const std::string& text, const std::string& series) {
  size_t at = 0;
  while ((at = text.find(series + " ", at)) != std::string::npos) {
    if (at == 0 || text[at - 1] == '\n') {
      const size_t start = at + series.size() + 1;
      double value = -1;
      if (absl::SimpleAtod(text.substr(start, text.find('\n', start) - start), &value)) return value;
    }
    at += series.size();
  }
  return -1;
}

RpcRecord Record(const char* method, absl::StatusCode code, double total_ms, double queue_ms = 0,
                 double imagine_ms = 0, float drop_ratio = -1) {
  RpcRecord r{method, "ipv4:127.0.0.1:1", "", "", code};
  r.total_ms = total_ms;
  r.queue_ms = queue_ms;
  r.imagine_ms = imagine_ms;
  r.drop_ratio = drop_ratio;
  return r;
}

TEST(ServerMetricsTest, CountsCallsByMethodCodeAndTransport) {
  ServerMetrics metrics;
  metrics.RecordRpc(Record("Rank", absl::StatusCode::kOk, 20, 2, 10, 0.5f), "grpc");
  metrics.RecordRpc(Record("Rank", absl::StatusCode::kOk, 30, 3, 12, 0.25f), "grpc");
  metrics.RecordRpc(Record("Rank", absl::StatusCode::kInvalidArgument, 1), "grpc");
  metrics.RecordRpc(Record("Rank", absl::StatusCode::kOk, 40, 4, 14, 0.5f), "http");
  metrics.RecordRpc(Record("Models.List", absl::StatusCode::kOk, 0.2), "grpc");
  const std::string text = metrics.Text();
  EXPECT_EQ(SampleValue(text, R"(sparseplan_requests_total{code="OK",method="Rank",transport="grpc"})"), 2)
      << text;
  EXPECT_EQ(SampleValue(text, R"(sparseplan_requests_total{code="OK",method="Rank",transport="http"})"), 1);
  EXPECT_EQ(SampleValue(
                text, R"(sparseplan_requests_total{code="INVALID_ARGUMENT",method="Rank",transport="grpc"})"),
            1);
  EXPECT_EQ(
      SampleValue(text, R"(sparseplan_requests_total{code="OK",method="Models.List",transport="grpc"})"), 1);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_request_seconds_count{method="Rank",transport="grpc"})"), 3);
  EXPECT_NEAR(SampleValue(text, R"(sparseplan_request_seconds_sum{method="Rank",transport="grpc"})"), 0.051,
              1e-9);
  EXPECT_EQ(
      SampleValue(text, R"(sparseplan_request_seconds_bucket{method="Rank",transport="grpc",le="0.025"})"),
      2);
  // Only the calls that imagined feed the engine-side histograms, by transport.
  EXPECT_EQ(SampleValue(text, R"(sparseplan_queue_seconds_count{transport="grpc"})"), 2);
  EXPECT_NEAR(SampleValue(text, R"(sparseplan_queue_seconds_sum{transport="grpc"})"), 0.005, 1e-9);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_queue_seconds_count{transport="http"})"), 1);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_imagine_seconds_count{transport="grpc"})"), 2);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_drop_ratio_count{transport="grpc"})"), 2);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_drop_ratio_bucket{transport="grpc",le="0.25"})"), 1);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_drop_ratio_bucket{transport="grpc",le="0.55"})"), 2);
}

TEST(ServerMetricsTest, BuildInfoIsOneSeriesAtOne) {
  ServerMetrics metrics(BuildInfo{"0.1.0", "v0.1.0-3-gabc", "AVX2, FMA"});
  EXPECT_EQ(SampleValue(metrics.Text(),
                        R"(sparseplan_build_info{cpu="AVX2, FMA",revision="v0.1.0-3-gabc",version="0.1.0"})"),
            1)
      << metrics.Text();
}

TEST(ServerMetricsTest, BatchSizesAreObservedExactlyPerEngineCall) {
  ServerMetrics metrics;
  // Two engine calls of 1 and 5 job slices: a mean would put both in the bucket of 3.
  metrics.ObserveEngineCall(1, 300);
  metrics.ObserveEngineCall(5, 700);
  const std::string text = metrics.Text();
  EXPECT_EQ(SampleValue(text, "sparseplan_batch_jobs_count"), 2) << text;
  EXPECT_EQ(SampleValue(text, "sparseplan_batch_jobs_sum"), 6);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_batch_jobs_bucket{le="1"})"), 1);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_batch_jobs_bucket{le="4"})"), 1);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_batch_jobs_bucket{le="6"})"), 2);
  EXPECT_EQ(SampleValue(text, "sparseplan_batch_rows_sum"), 1000);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_batch_rows_bucket{le="256"})"), 0);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_batch_rows_bucket{le="512"})"), 1);
  EXPECT_EQ(SampleValue(text, R"(sparseplan_batch_rows_bucket{le="1024"})"), 2);
}

TEST(ServerMetricsTest, SamplesTurnCounterDeltasIntoSeries) {
  ServerMetrics metrics;
  Batcher::Counters c;
  c.engine_calls = 2;
  c.jobs_run = 5;
  c.chunks_run = 6;
  c.rows = 1000;
  c.jobs_expired = 1;
  c.jobs_rejected = 3;
  c.chunks_dropped = 4;
  metrics.Sample(c, /*queued_jobs=*/4, /*active_sessions=*/2);
  std::string text = metrics.Text();
  EXPECT_EQ(SampleValue(text, "sparseplan_engine_calls_total"), 2) << text;
  EXPECT_EQ(SampleValue(text, "sparseplan_tokens_total"), 1000);
  EXPECT_EQ(SampleValue(text, "sparseplan_jobs_expired_total"), 1);
  EXPECT_EQ(SampleValue(text, "sparseplan_jobs_cancelled_total"), 0);
  EXPECT_EQ(SampleValue(text, "sparseplan_jobs_rejected_total"), 3);
  EXPECT_EQ(SampleValue(text, "sparseplan_chunks_dropped_total"), 4);
  EXPECT_EQ(SampleValue(text, "sparseplan_queue_depth"), 4);
  EXPECT_EQ(SampleValue(text, "sparseplan_active_sessions"), 2);
  // Samples observe no batch sizes (the engine-call observer does).
  EXPECT_EQ(SampleValue(text, "sparseplan_batch_jobs_count"), 0);

  // The same counters again, or older ones, add nothing; gauges follow the latest sample.
  metrics.Sample(c, 0, 0);
  Batcher::Counters older;
  metrics.Sample(older, 0, 1);
  c.engine_calls = 3;
  c.jobs_run = 6;
  c.chunks_run = 7;
  c.rows = 1100;
  metrics.Sample(c, 0, 1);
  text = metrics.Text();
  EXPECT_EQ(SampleValue(text, "sparseplan_engine_calls_total"), 3) << text;
  EXPECT_EQ(SampleValue(text, "sparseplan_tokens_total"), 1100);
  EXPECT_EQ(SampleValue(text, "sparseplan_jobs_expired_total"), 1);
  EXPECT_EQ(SampleValue(text, "sparseplan_queue_depth"), 0);
  EXPECT_EQ(SampleValue(text, "sparseplan_active_sessions"), 1);
}

}  // namespace
}  // namespace sparseplan::server
