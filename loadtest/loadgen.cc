#include "loadtest/loadgen.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/ops/percentile.h"
#include "loadtest/latency_histogram.h"
#include "loadtest/sweep_plot.h"
#include "sparseplan/v1/models.grpc.pb.h"

namespace sparseplan::loadtest {
namespace {

using Clock = std::chrono::steady_clock;

// Every robot thread's samples.
struct Results {
  std::mutex mu;
  std::vector<Sample> samples;
  void Add(const Sample& s) {
    std::lock_guard<std::mutex> lock(mu);
    samples.push_back(s);
  }
};

// Open-loop runs at each rate of o.sweep_rates, one after another: a progress line each on `err`, the JSON
// array on `out` and, with o.plot, its plot.
absl::Status RunSweep(LoadgenOptions o, const LoadTarget& target, std::ostream& out, std::ostream& err) {
  nlohmann::json runs = nlohmann::json::array();
  for (double rate : o.sweep_rates) {
    o.rate = rate;
    runs.push_back(RunLoad(o, target));
    const auto& r = runs.back();
    err << absl::StrFormat("rate %.2f/s: %.2f ok/s, p50 %.1f ms, p99 %.1f ms, %d of %d not OK\n", rate,
                           r["throughput_rps"].get<double>(), r["latency_ms"]["p50"].get<double>(),
                           r["latency_ms"]["p99"].get<double>(),
                           r["requests"].get<int>() - r["ok"].get<int>(), r["requests"].get<int>());
  }
  out << runs.dump(2) << "\n";
  if (o.plot.empty()) return absl::OkStatus();
  return WriteSweepPlot(runs, o.mode, o.plot);
}

// The one-line report of a RunLoad summary, and a line per gRPC code.
void PrintSummary(const LoadgenOptions& o, const nlohmann::json& s, std::ostream& out) {
  const auto& l = s["latency_ms"];
  const auto& m = s["server_ms_p50"];
  out << absl::StrFormat(
      "%s x%d robots (%s): %d ok of %d in %.1f s = %.2f req/s; latency ms p50 %.1f p90 %.1f p99 %.1f "
      "p99.9 %.1f; server p50 ms: decode %.2f encode %.2f queue %.2f imagine %.2f total %.2f; "
      "batched with p50 %.0f\n",
      o.mode, o.robots, o.rate > 0 ? "open loop" : "closed loop", s["ok"].get<int>(),
      s["requests"].get<int>(), s["seconds"].get<double>(), s["throughput_rps"].get<double>(),
      l["p50"].get<double>(), l["p90"].get<double>(), l["p99"].get<double>(), l["p999"].get<double>(),
      m["decode"].get<double>(), m["encode"].get<double>(), m["queue"].get<double>(),
      m["imagine"].get<double>(), m["total"].get<double>(), s["batched_with_p50"].get<double>());
  for (const auto& [code, n] : s["codes"].get<std::map<std::string, int>>()) {
    out << absl::StrFormat("  code %s: %d\n", code, n);
  }
}

}  // namespace

absl::StatusOr<LoadTarget> ConnectLoadTarget(const LoadgenOptions& o) {
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (!o.tls_ca.empty()) {
    std::ifstream in(o.tls_ca);
    std::stringstream ss;
    ss << in.rdbuf();
    grpc::SslCredentialsOptions tls;
    tls.pem_root_certs = ss.str();
    creds = grpc::SslCredentials(tls);
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetLoadBalancingPolicyName(o.load_balancing);  // over the target's addresses (replicas)
  LoadTarget target;
  target.channel = grpc::CreateCustomChannel(o.target, creds, args);
  if (!target.channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10))) {
    return absl::UnavailableError(absl::StrCat("cannot connect to ", o.target));
  }
  auto models = v1::Models::NewStub(target.channel);
  grpc::ClientContext ctx;
  if (!o.api_key.empty()) ctx.AddMetadata("x-api-key", o.api_key);
  v1::DescribeModelRequest req;
  req.mutable_model()->set_name(o.model.empty() ? "default" : o.model);
  v1::ModelDescription d;
  grpc::Status st = models->Describe(&ctx, req, &d);
  if (!st.ok()) {
    return absl::Status(static_cast<absl::StatusCode>(st.error_code()),
                        absl::StrCat("Models.Describe: ", st.error_message()));
  }
  target.shape = {d.image_size(),
                  d.frameskip(),
                  d.action_dim(),
                  d.proprio_dim(),
                  std::vector<float>(d.action_low().begin(), d.action_low().end()),
                  std::vector<float>(d.action_high().begin(), d.action_high().end())};
  return target;
}

nlohmann::json RunLoad(const LoadgenOptions& o, const LoadTarget& target) {
  const ModelShape& shape = target.shape;
  Results results;
  const auto start = Clock::now();
  const auto measure_from = start + std::chrono::microseconds(static_cast<int64_t>(o.warmup_s * 1e6));
  const auto stop_at = measure_from + std::chrono::microseconds(static_cast<int64_t>(o.duration_s * 1e6));
  std::vector<std::thread> threads;
  std::atomic<int64_t> next_arrival_index{0};
  // Open loop: arrival times are fixed in advance from one Poisson stream shared by all threads.
  std::vector<Clock::time_point> arrivals;
  if (o.rate > 0) {
    std::mt19937_64 rng(o.seed);
    std::exponential_distribution<double> gap(o.rate);
    for (auto t = start; t < stop_at;) {
      t += std::chrono::microseconds(static_cast<int64_t>(gap(rng) * 1e6));
      arrivals.push_back(t);
    }
  }
  for (int r = 0; r < o.robots; ++r) {
    threads.emplace_back([&, r] {
      auto stub = v1::Planner::NewStub(target.channel);
      std::mt19937_64 rng(o.seed * 7919 + r);
      const v1::Goal goal = RobotGoal(shape, r);
      // A request answered by `done`, scheduled at `scheduled`: counted when it started in the measured
      // window.
      auto record = [&](Sample& s, Clock::time_point scheduled, Clock::time_point done) {
        s.latency_ms = std::chrono::duration<double, std::milli>(done - scheduled).count();
        if (scheduled >= measure_from && done <= stop_at + std::chrono::seconds(60)) results.Add(s);
      };
      // --period-ms: waits for this robot's next send time; a late answer moves the schedule (no burst to
      // catch up). Robots start spread over one period.
      const auto period = std::chrono::microseconds(static_cast<int64_t>(o.period_ms * 1e3));
      Clock::time_point next_send = start + period * r / o.robots;
      auto pace = [&] {
        if (o.period_ms <= 0) return;
        std::this_thread::sleep_until(next_send);
        next_send = std::max(Clock::now(), next_send) + period;
      };
      if (o.mode == "stream") {
        // Reopens the session after a broken stream (its failure is one sample with the stream's code).
        while (Clock::now() < stop_at) {
          StreamSession session(*stub, o, shape, r, goal);
          bool ok = true;
          for (int step = 0; ok && Clock::now() < stop_at; ++step) {
            pace();
            const auto scheduled = Clock::now();
            Sample s{};
            ok = session.Step(step, rng, &s);
            const auto done = Clock::now();
            s.code = ok ? 0 : session.Finish();
            record(s, scheduled, done);
          }
          session.Finish();
        }
        return;
      }
      for (int step = 0;; ++step) {
        Clock::time_point scheduled;
        if (o.rate > 0) {
          const int64_t i = next_arrival_index.fetch_add(1);
          if (i >= static_cast<int64_t>(arrivals.size())) return;
          scheduled = arrivals[i];
          std::this_thread::sleep_until(scheduled);
        } else {
          pace();
          scheduled = Clock::now();
          if (scheduled >= stop_at) return;
        }
        Sample s{};
        s.code = UnaryRequest(*stub, o, shape, r, step * shape.frameskip, goal, rng, &s);
        record(s, scheduled, Clock::now());
      }
    });
  }
  for (auto& t : threads) t.join();
  const double wall = std::chrono::duration<double>(std::min(Clock::now(), stop_at) - measure_from).count();

  LatencyHistogram ok_latency;
  std::vector<double> queue_ms, total_ms, decode_ms, encode_ms, imagine_ms, batched;
  std::map<std::string, int> by_code;
  for (const Sample& s : results.samples) {
    by_code[std::to_string(s.code)]++;
    if (s.code == 0) {
      ok_latency.Record(s.latency_ms);
      queue_ms.push_back(s.server_queue_ms);
      total_ms.push_back(s.server_total_ms);
      decode_ms.push_back(s.server_decode_ms);
      encode_ms.push_back(s.server_encode_ms);
      imagine_ms.push_back(s.server_imagine_ms);
      batched.push_back(static_cast<double>(s.batched_with));
    }
  }
  return nlohmann::json{{"target", o.target},
                        {"mode", o.mode},
                        {"robots", o.robots},
                        {"period_ms", o.period_ms},
                        {"open_loop_rate", o.rate},
                        {"candidates", o.candidates},
                        {"drop_ratio", o.drop_ratio},
                        {"seconds", wall},
                        {"requests", results.samples.size()},
                        {"ok", ok_latency.count()},
                        {"throughput_rps", static_cast<double>(ok_latency.count()) / std::max(wall, 1e-9)},
                        {"latency_ms",  // OK calls, from the histogram (within 0.4%)
                         {{"p50", ok_latency.Percentile(50)},
                          {"p90", ok_latency.Percentile(90)},
                          {"p99", ok_latency.Percentile(99)},
                          {"p999", ok_latency.Percentile(99.9)}}},
                        {"server_queue_ms_p50", Percentile(queue_ms, 50)},
                        {"server_ms_p50",
                         {{"decode", Percentile(decode_ms, 50)},
                          {"encode", Percentile(encode_ms, 50)},
                          {"queue", Percentile(queue_ms, 50)},
                          {"imagine", Percentile(imagine_ms, 50)},
                          {"total", Percentile(total_ms, 50)}}},
                        {"batched_with_p50", Percentile(batched, 50)},
                        {"session_ids", !o.no_session_id},
                        {"codes", by_code}};
}

absl::Status RunLoadgen(const LoadgenOptions& o, std::ostream& out, std::ostream& err) {
  auto target = ConnectLoadTarget(o);
  if (!target.ok()) return target.status();
  if (!o.sweep_rates.empty()) return RunSweep(o, *target, out, err);
  const nlohmann::json summary = RunLoad(o, *target);
  if (o.json) {
    out << summary.dump(2) << "\n";
  } else {
    PrintSummary(o, summary, out);
  }
  return absl::OkStatus();
}

}  // namespace sparseplan::loadtest
