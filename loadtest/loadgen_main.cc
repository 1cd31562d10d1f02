// sparseplan-loadgen: drives a planning server with many simulated robots and reports latency
// percentiles (p50 / p90 / p99 / p99.9 of OK calls, from a high-resolution histogram:
// loadtest/latency_histogram.h), throughput and errors by code.
//
// Closed loop (default): each of --robots robots sends its next request as soon as the previous one
// answered (a robot replanning as fast as it can). Open loop (--rate R): requests arrive as a Poisson
// process of R per second regardless of answers, so slow answers cannot hide queueing (no coordinated
// omission); latency is measured from each request's scheduled arrival time. --period-ms P paces the
// closed loop like robots at a control rate: each robot sends at most one request per P ms (the next one
// at once when an answer took longer than P), so the load leaves the server the headroom a deployment has.
//
// Like real robots, each robot keeps one goal for the whole run and names its session (session_id
// "loadgen-<robot>"), so the server can reuse the goal's encoding; --no-session-id sends none.
//
// --mode stream: each robot holds one Planner.Stream session (the SmolVLA-style async pattern): it opens
// the session with its goal, then sends an observation (with the frameskip actions executed since the
// previous one and K candidate chunks to rank) and waits for the answer before sending the next. After
// num_hist observations the server's session ring holds a full history window.
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "CLI/CLI.hpp"
#include "loadtest/latency_histogram.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/mutex.h"
#include "nlohmann/json.hpp"
#include "sparseplan/v1/models.grpc.pb.h"
#include "sparseplan/v1/planner.grpc.pb.h"

namespace {

using Clock = std::chrono::steady_clock;
namespace v1 = sparseplan::v1;

struct Flags {
  std::string target = "127.0.0.1:50051";
  std::string mode = "rank";  // rank | plan | stream
  int robots = 16;
  double duration_s = 20;
  double warmup_s = 2;
  double rate = 0;  // > 0: open loop
  double period_ms = 0;  // > 0: closed loop paced, one request per robot per period
  int candidates = 10;
  int horizon = 5;
  float drop_ratio = 0.5f;
  int cem_samples = 100, cem_topk = 10, cem_iterations = 10;
  double deadline_ms = 60000;
  std::string api_key, tls_ca, model;
  bool json = false;
  bool no_session_id = false;
  uint64_t seed = 1;
};

struct Sample {
  double latency_ms;
  int code;
  double server_queue_ms, server_total_ms, server_decode_ms, server_encode_ms, server_imagine_ms;
  int64_t batched_with;
};

struct Results {
  std::mutex mu;
  std::vector<Sample> samples;
  void Add(const Sample& s) {
    std::lock_guard<std::mutex> lock(mu);
    samples.push_back(s);
  }
};

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::ceil(p / 100.0 * v.size())) - (p > 0 ? 1 : 0));
  return v[i];
}

v1::Image SyntheticImage(int size, int robot, int step) {
  v1::Image img;
  v1::RawImage* raw = img.mutable_raw();
  raw->set_width(size);
  raw->set_height(size);
  raw->set_channels(3);
  std::string data(static_cast<size_t>(size) * size * 3, 0);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      char* p = &data[(static_cast<size_t>(y) * size + x) * 3];
      p[0] = static_cast<char>((x * 4 + robot * 13 + step) & 0xff);
      p[1] = static_cast<char>((y * 4 + robot * 7) & 0xff);
      p[2] = static_cast<char>(90);
    }
  raw->set_data(std::move(data));
  return img;
}

struct ModelShape {
  int image_size = 64, frameskip = 5, action_dim = 2, proprio_dim = 4;
  std::vector<float> low, high;
};

void Record(const v1::ServerTimings& t, const v1::ImaginationReport& im, Sample* s) {
  s->server_queue_ms = t.queue_ms();
  s->server_total_ms = t.total_ms();
  s->server_decode_ms = t.decode_ms();
  s->server_encode_ms = t.encode_ms();
  s->server_imagine_ms = t.imagine_ms();
  s->batched_with = im.batched_with();
}

// A robot's fixed goal (it keeps one target for the whole run).
v1::Goal RobotGoal(const ModelShape& m, int robot) {
  v1::Goal goal;
  *goal.mutable_image() = SyntheticImage(m.image_size, robot + 1000, 0);
  for (int i = 0; i < m.proprio_dim; ++i) goal.add_proprio(0.5f);
  return goal;
}

// (K, H * frameskip, action_dim) uniform random candidates within the action bounds.
void RandomCandidates(const Flags& f, const ModelShape& m, std::mt19937_64& rng, v1::FloatArray* c) {
  const int rows = f.horizon * m.frameskip;
  c->add_shape(f.candidates);
  c->add_shape(rows);
  c->add_shape(m.action_dim);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int k = 0; k < f.candidates * rows; ++k)
    for (int a = 0; a < m.action_dim; ++a) c->add_values(m.low[a] + (m.high[a] - m.low[a]) * u(rng));
}

v1::PlanningSettings Settings(const Flags& f, int robot, int step) {
  v1::PlanningSettings settings;
  settings.set_drop_ratio(f.drop_ratio);
  settings.set_seed(f.seed + robot * 1000003ull + step);
  settings.mutable_cem()->set_horizon(f.horizon);
  settings.mutable_cem()->set_samples(f.cem_samples);
  settings.mutable_cem()->set_topk(f.cem_topk);
  settings.mutable_cem()->set_iterations(f.cem_iterations);
  return settings;
}

// One robot's Stream session: opened with the robot's goal on construction; Step sends one observation
// and waits for its chunk; Finish ends the stream and gives its gRPC code.
class StreamSession {
 public:
  StreamSession(v1::Planner::Stub& stub, const Flags& f, const ModelShape& m, int robot, const v1::Goal& goal)
      : f_(f), m_(m), robot_(robot) {
    if (!f.api_key.empty()) ctx_.AddMetadata("x-api-key", f.api_key);
    stream_ = stub.Stream(&ctx_);
    v1::StreamRequest open;
    v1::OpenSession* o = open.mutable_open();
    o->mutable_model()->set_name(f.model);
    *o->mutable_goal() = goal;
    *o->mutable_settings() = Settings(f, robot, 0);
    if (!f.no_session_id) o->set_session_id("loadgen-" + std::to_string(robot));
    v1::StreamResponse opened;
    ok_ = stream_->Write(open) && stream_->Read(&opened) && opened.has_opened();
  }

  // Sends observation `step` and waits for its chunk; false when the stream broke (see Finish).
  bool Step(int step, std::mt19937_64& rng, Sample* s) {
    if (!ok_) return false;
    v1::StreamRequest req;
    v1::StreamObservation* so = req.mutable_observation();
    v1::Observation* obs = so->mutable_observation();
    *obs->mutable_image() = SyntheticImage(m_.image_size, robot_, step);
    for (int i = 0; i < m_.proprio_dim; ++i) obs->add_proprio(0.0f);
    obs->set_timestep(static_cast<int64_t>(step) * m_.frameskip);
    if (step > 0) {
      v1::FloatArray* ex = so->mutable_executed_actions();
      ex->add_shape(m_.frameskip);
      ex->add_shape(m_.action_dim);
      for (int i = 0; i < m_.frameskip * m_.action_dim; ++i) ex->add_values(0.0f);
    }
    RandomCandidates(f_, m_, rng, so->mutable_candidates());
    v1::StreamResponse resp;
    ok_ = stream_->Write(req) && stream_->Read(&resp) && resp.has_chunk();
    if (ok_) Record(resp.chunk().timings(), resp.chunk().imagination(), s);
    return ok_;
  }

  // Ends the stream (once; later calls return the same code): the server's status, UNKNOWN for a stream
  // that broke with an OK status.
  int Finish() {
    if (code_ >= 0) return code_;
    stream_->WritesDone();
    v1::StreamResponse ignored;
    while (stream_->Read(&ignored)) {
    }
    const grpc::Status st = stream_->Finish();
    code_ = st.ok() && !ok_ ? grpc::StatusCode::UNKNOWN : st.error_code();
    return code_;
  }

 private:
  const Flags& f_;
  const ModelShape& m_;
  const int robot_;
  grpc::ClientContext ctx_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::StreamRequest, v1::StreamResponse>> stream_;
  bool ok_ = false;
  int code_ = -1;
};

// One request of the chosen mode; returns the gRPC code.
int OneRequest(v1::Planner::Stub& stub, const Flags& f, const ModelShape& m, int robot, int step, const v1::Goal& goal,
               std::mt19937_64& rng, Sample* s) {
  const std::string session_id = f.no_session_id ? "" : "loadgen-" + std::to_string(robot);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::microseconds(static_cast<int64_t>(f.deadline_ms * 1e3)));
  if (!f.api_key.empty()) ctx.AddMetadata("x-api-key", f.api_key);
  v1::History history;
  v1::Observation* obs = history.add_observations();
  *obs->mutable_image() = SyntheticImage(m.image_size, robot, step);
  for (int i = 0; i < m.proprio_dim; ++i) obs->add_proprio(0.0f);
  obs->set_timestep(step);
  const v1::PlanningSettings settings = Settings(f, robot, step);
  grpc::Status st;
  if (f.mode == "plan") {
    v1::PlanRequest req;
    req.mutable_model()->set_name(f.model);
    *req.mutable_history() = history;
    *req.mutable_goal() = goal;
    *req.mutable_settings() = settings;
    req.set_session_id(session_id);
    v1::PlanResponse resp;
    st = stub.Plan(&ctx, req, &resp);
    Record(resp.timings(), resp.imagination(), s);
  } else {
    v1::RankRequest req;
    req.mutable_model()->set_name(f.model);
    *req.mutable_history() = history;
    *req.mutable_goal() = goal;
    *req.mutable_settings() = settings;
    req.set_session_id(session_id);
    RandomCandidates(f, m, rng, req.mutable_candidates());
    v1::RankResponse resp;
    st = stub.Rank(&ctx, req, &resp);
    Record(resp.timings(), resp.imagination(), s);
  }
  return st.error_code();
}

}  // namespace

// One measured run at f.rate (0: closed loop) with f.robots robots: the summary JSON.
nlohmann::json RunLoad(const Flags& f, const std::shared_ptr<grpc::Channel>& channel, const ModelShape& shape) {
  Results results;
  const auto start = Clock::now();
  const auto measure_from = start + std::chrono::microseconds(static_cast<int64_t>(f.warmup_s * 1e6));
  const auto stop_at = measure_from + std::chrono::microseconds(static_cast<int64_t>(f.duration_s * 1e6));
  std::vector<std::thread> threads;
  std::atomic<int64_t> next_arrival_index{0};
  // Open loop: arrival times are fixed in advance from one Poisson stream shared by all threads.
  std::vector<Clock::time_point> arrivals;
  if (f.rate > 0) {
    std::mt19937_64 rng(f.seed);
    std::exponential_distribution<double> gap(f.rate);
    for (auto t = start; t < stop_at;) {
      t += std::chrono::microseconds(static_cast<int64_t>(gap(rng) * 1e6));
      arrivals.push_back(t);
    }
  }
  for (int r = 0; r < f.robots; ++r) {
    threads.emplace_back([&, r] {
      auto stub = v1::Planner::NewStub(channel);
      std::mt19937_64 rng(f.seed * 7919 + r);
      const v1::Goal goal = RobotGoal(shape, r);
      // A request answered by `done`, scheduled at `scheduled`: counted when it started in the measured window.
      auto record = [&](Sample& s, Clock::time_point scheduled, Clock::time_point done) {
        s.latency_ms = std::chrono::duration<double, std::milli>(done - scheduled).count();
        if (scheduled >= measure_from && done <= stop_at + std::chrono::seconds(60)) results.Add(s);
      };
      // --period-ms: waits for this robot's next send time; a late answer moves the schedule (no burst to
      // catch up). Robots start spread over one period.
      const auto period = std::chrono::microseconds(static_cast<int64_t>(f.period_ms * 1e3));
      Clock::time_point next_send = start + period * r / f.robots;
      auto pace = [&] {
        if (f.period_ms <= 0) return;
        std::this_thread::sleep_until(next_send);
        next_send = std::max(Clock::now(), next_send) + period;
      };
      if (f.mode == "stream") {
        // Reopens the session after a broken stream (its failure is one sample with the stream's code).
        while (Clock::now() < stop_at) {
          StreamSession session(*stub, f, shape, r, goal);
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
        if (f.rate > 0) {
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
        s.code = OneRequest(*stub, f, shape, r, step * shape.frameskip, goal, rng, &s);
        record(s, scheduled, Clock::now());
      }
    });
  }
  for (auto& t : threads) t.join();
  const double wall = std::chrono::duration<double>(std::min(Clock::now(), stop_at) - measure_from).count();

  sparseplan::loadtest::LatencyHistogram ok_latency;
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
  return nlohmann::json{{"target", f.target},
                        {"mode", f.mode},
                        {"robots", f.robots},
                        {"period_ms", f.period_ms},
                        {"open_loop_rate", f.rate},
                        {"candidates", f.candidates},
                        {"drop_ratio", f.drop_ratio},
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
                        {"session_ids", !f.no_session_id},
                        {"codes", by_code}};
}

// Open-loop runs at each rate of `rates`, one after another: a JSON array on stdout and, with `plot`, a PNG
// of p50 / p99 latency (log scale) and the refused share against the offered load.
int Sweep(Flags f, const std::shared_ptr<grpc::Channel>& channel, const ModelShape& shape,
          const std::vector<double>& rates, const std::string& plot) {
  nlohmann::json runs = nlohmann::json::array();
  for (double rate : rates) {
    f.rate = rate;
    runs.push_back(RunLoad(f, channel, shape));
    const auto& r = runs.back();
    std::fprintf(stderr, "rate %.2f/s: %.2f ok/s, p50 %.1f ms, p99 %.1f ms, %d of %d not OK\n", rate,
                 r["throughput_rps"].get<double>(), r["latency_ms"]["p50"].get<double>(),
                 r["latency_ms"]["p99"].get<double>(), r["requests"].get<int>() - r["ok"].get<int>(),
                 r["requests"].get<int>());
  }
  std::cout << runs.dump(2) << "\n";
  if (plot.empty()) return 0;
  // Axes: offered load (x, linear), latency ms (left, log10), refused share (dashed, 0..1 over the height).
  const int W = 720, H = 420, left = 70, right = 20, top = 30, bottom = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double max_rate = 0, lo = 1e9, hi = 0;
  for (const auto& r : runs) {
    max_rate = std::max(max_rate, r["open_loop_rate"].get<double>());
    for (const char* q : {"p50", "p99"}) {
      const double v = r["latency_ms"][q].get<double>();
      if (v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
    }
  }
  if (hi <= 0) lo = 1, hi = 10;
  const double llo = std::floor(std::log10(lo)), lhi = std::max(llo + 1, std::ceil(std::log10(hi)));
  auto X = [&](double rate) { return left + static_cast<int>((W - left - right) * rate / std::max(max_rate, 1e-9)); };
  auto Y = [&](double ms) {
    return top + static_cast<int>((H - top - bottom) * (1.0 - (std::log10(std::max(ms, 1e-3)) - llo) / (lhi - llo)));
  };
  auto Yshare = [&](double share) { return top + static_cast<int>((H - top - bottom) * (1.0 - share)); };
  cv::rectangle(img, {left, top}, {W - right, H - bottom}, cv::Scalar(0, 0, 0), 1);
  for (double e = llo; e <= lhi; e += 1) {
    cv::line(img, {left, Y(std::pow(10, e))}, {W - right, Y(std::pow(10, e))}, cv::Scalar(220, 220, 220), 1);
    cv::putText(img, absl::StrFormat("%g ms", std::pow(10, e)), {5, Y(std::pow(10, e)) + 4}, cv::FONT_HERSHEY_SIMPLEX,
                0.4, cv::Scalar(0, 0, 0), 1);
  }
  cv::putText(img, absl::StrFormat("offered load (requests/s, 0..%.1f)", max_rate), {left + 150, H - 15},
              cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, absl::StrFormat("%s latency p50 (blue), p99 (red); gray dashed: not-OK share, 0..1 bottom to top", f.mode),
              {left, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  struct Series {
    const char* key;
    cv::Scalar color;
  };
  for (const Series& s : {Series{"p50", cv::Scalar(200, 80, 0)}, Series{"p99", cv::Scalar(0, 0, 200)}}) {
    cv::Point prev(-1, -1);
    for (const auto& r : runs) {
      const cv::Point p(X(r["open_loop_rate"].get<double>()), Y(r["latency_ms"][s.key].get<double>()));
      cv::circle(img, p, 3, s.color, cv::FILLED);
      if (prev.x >= 0) cv::line(img, prev, p, s.color, 2);
      prev = p;
    }
  }
  cv::Point prev(-1, -1);
  for (const auto& r : runs) {
    const int n = r["requests"].get<int>();
    const double share = n > 0 ? 1.0 - static_cast<double>(r["ok"].get<int>()) / n : 0.0;
    const cv::Point p(X(r["open_loop_rate"].get<double>()), Yshare(share));
    if (prev.x >= 0) {
      for (int k = 0; k < 10; k += 2) {
        cv::line(img, prev + (p - prev) * k / 10, prev + (p - prev) * (k + 1) / 10, cv::Scalar(120, 120, 120), 1);
      }
    }
    prev = p;
  }
  if (!cv::imwrite(plot, img)) {
    std::cerr << "sparseplan-loadgen: --plot: cannot write " << plot << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  // Debian builds Abseil without NDEBUG, which turns on Mutex deadlock detection: every Lock then
  // updates a process-wide lock graph under a global mutex (measured: ~5% of the gRPC threads' time
  // under load). Tests keep it on; the binaries turn it off.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  Flags f;
  CLI::App app{"sparseplan-loadgen: many simulated robots against a planning server"};
  app.add_option("--target", f.target, "server host:port");
  app.add_option("--mode", f.mode,
                 "rank (K given candidates), plan (server-side CEM) or stream (one Planner.Stream session per "
                 "robot ranking K candidates per observation; closed loop only)")
      ->check(CLI::IsMember({"rank", "plan", "stream"}));
  app.add_option("--robots", f.robots, "concurrent robots (closed loop) or client threads (open loop)")->check(CLI::Range(1, 4096));
  app.add_option("--duration-s", f.duration_s, "measured seconds")->check(CLI::Range(0.1, 86400.0));
  app.add_option("--warmup-s", f.warmup_s, "unmeasured seconds first")->check(CLI::Range(0.0, 3600.0));
  app.add_option("--rate", f.rate, "open loop: Poisson arrivals per second over all robots (0: closed loop)")->check(CLI::Range(0.0, 1e6));
  app.add_option("--period-ms", f.period_ms,
                 "closed loop: each robot sends at most one request per period, like a robot at its control rate "
                 "(0: back to back)")
      ->check(CLI::Range(0.0, 3.6e6));
  app.add_option("--candidates", f.candidates, "K candidates per Rank")->check(CLI::Range(1, 4096));
  app.add_option("--horizon", f.horizon, "H planned steps")->check(CLI::Range(1, 64));
  app.add_option("--drop-ratio", f.drop_ratio, "token drop ratio")->check(CLI::Range(0.0, 0.99));
  app.add_option("--cem-samples", f.cem_samples, "CEM samples (plan mode)");
  app.add_option("--cem-topk", f.cem_topk, "CEM elites (plan mode)");
  app.add_option("--cem-iterations", f.cem_iterations, "CEM iterations (plan mode)");
  app.add_option("--deadline-ms", f.deadline_ms, "per-request deadline");
  app.add_option("--model", f.model, "model name (default: the server's default)");
  app.add_option("--api-key", f.api_key, "x-api-key to send");
  app.add_option("--tls-ca", f.tls_ca, "PEM CA: connect with TLS");
  app.add_option("--seed", f.seed, "seed for candidates and planning");
  app.add_flag("--json", f.json, "print one JSON object");
  app.add_flag("--no-session-id", f.no_session_id,
               "send no session_id (the server then re-encodes every robot's goal on every request)");
  std::vector<double> sweep;
  std::string plot;
  app.add_option("--sweep-rates", sweep,
                 "open-loop runs at each of these rates (requests/s), one after another: a JSON array of "
                 "summaries on stdout")
      ->delimiter(',')
      ->check(CLI::PositiveNumber);
  app.add_option("--plot", plot, "with --sweep-rates: write latency (p50, p99) and refusals vs offered load as PNG");
  CLI11_PARSE(app, argc, argv);
  if (!plot.empty() && sweep.empty()) {
    std::cerr << "sparseplan-loadgen: --plot needs --sweep-rates\n";
    return 2;
  }
  if (!sweep.empty() && f.mode == "stream") {
    std::cerr << "sparseplan-loadgen: --sweep-rates: stream mode is closed loop only\n";
    return 2;
  }
  if (f.period_ms > 0 && (f.rate > 0 || !sweep.empty())) {
    std::cerr << "sparseplan-loadgen: --period-ms paces the closed loop; it does not go with --rate or --sweep-rates\n";
    return 2;
  }
  if (f.mode == "stream" && f.rate > 0) {
    std::cerr << "sparseplan-loadgen: --rate: stream mode is closed loop only (each robot waits for its answer)\n";
    return 2;
  }

  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (!f.tls_ca.empty()) {
    std::ifstream in(f.tls_ca);
    std::stringstream ss;
    ss << in.rdbuf();
    grpc::SslCredentialsOptions o;
    o.pem_root_certs = ss.str();
    creds = grpc::SslCredentials(o);
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  auto channel = grpc::CreateCustomChannel(f.target, creds, args);
  if (!channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10))) {
    std::cerr << "sparseplan-loadgen: cannot connect to " << f.target << "\n";
    return 1;
  }
  ModelShape shape;
  {
    auto models = v1::Models::NewStub(channel);
    grpc::ClientContext ctx;
    if (!f.api_key.empty()) ctx.AddMetadata("x-api-key", f.api_key);
    v1::DescribeModelRequest req;
    req.mutable_model()->set_name(f.model.empty() ? "default" : f.model);
    v1::ModelDescription d;
    grpc::Status st = models->Describe(&ctx, req, &d);
    if (!st.ok()) {
      std::cerr << "sparseplan-loadgen: Models.Describe: " << st.error_message() << "\n";
      return 1;
    }
    shape = {d.image_size(), d.frameskip(), d.action_dim(), d.proprio_dim(),
             std::vector<float>(d.action_low().begin(), d.action_low().end()),
             std::vector<float>(d.action_high().begin(), d.action_high().end())};
  }

  if (!sweep.empty()) return Sweep(f, channel, shape, sweep, plot);
  const nlohmann::json out = RunLoad(f, channel, shape);
  const std::map<std::string, int> by_code = out["codes"].get<std::map<std::string, int>>();
  if (f.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    const auto& l = out["latency_ms"];
    const auto& m = out["server_ms_p50"];
    std::printf("%s x%d robots (%s): %d ok of %d in %.1f s = %.2f req/s; latency ms p50 %.1f p90 %.1f p99 %.1f "
                "p99.9 %.1f; server p50 ms: decode %.2f encode %.2f queue %.2f imagine %.2f total %.2f; "
                "batched with p50 %.0f\n",
                f.mode.c_str(), f.robots, f.rate > 0 ? "open loop" : "closed loop", out["ok"].get<int>(),
                out["requests"].get<int>(), out["seconds"].get<double>(), out["throughput_rps"].get<double>(),
                l["p50"].get<double>(), l["p90"].get<double>(), l["p99"].get<double>(), l["p999"].get<double>(),
                m["decode"].get<double>(), m["encode"].get<double>(), m["queue"].get<double>(),
                m["imagine"].get<double>(), m["total"].get<double>(), out["batched_with_p50"].get<double>());
    for (const auto& [code, n] : by_code) std::printf("  code %s: %d\n", code.c_str(), n);
  }
  return 0;
}
