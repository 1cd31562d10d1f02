// engine_bench: the engine's speed against this machine's own GEMM roofline.
//
// Measures (1) the fp32 GEMM peak through the engine's Linear (the roofline), (2) one predictor call
// (full 3-frame window) at DINO-WM scale and at the small default scale for drop ratios 0..0.9, with
// the per-stage breakdown, and (3) a CEM iteration's rollout: K = 100 candidates, H = 5 steps from one
// observed frame (window lengths 1, 2, 3, 3, 3). Prints a summary table (time relative to drop 0,
// fraction of peak) after the Google Benchmark output.
//
//   engine_bench [--threads=N] [--bundle=DIR] [--rollout] [--batch=B] [benchmark flags]
//     --bundle=DIR  use this DINO-WM-scale bundle (e.g. written by bench/torch_rollout_bench.py) so the
//                   PyTorch comparison runs on identical weights; default: random weights.
//     --rollout     also time the K=100, H=5 rollout (about a minute per drop ratio at DINO-WM scale).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/rollout.h"
#include "core/model/world_model.h"
#include "core/ops/linear.h"
#include "core/ops/rng.h"

namespace sparseplan {
namespace {

int g_threads = 2;
int g_batch = 8;
std::string g_bundle;
double g_peak_gflops = 0;

struct Measured {
  double seconds = 0;  // median per iteration
  double gflops = 0;
  StageTimes stages;  // per iteration
};
std::map<std::string, Measured> g_results;

ComputePool& Pool() {
  static ComputePool pool(g_threads);
  return pool;
}

const WorldModel& Model(const std::string& scale) {
  static std::map<std::string, std::unique_ptr<WorldModel>> models;
  auto it = models.find(scale);
  if (it != models.end()) return *it->second;
  std::unique_ptr<WorldModel> m;
  if (scale == "dinowm" && !g_bundle.empty()) {
    auto loaded = WorldModel::Load(g_bundle);
    if (!loaded.ok()) {
      std::fprintf(stderr, "engine_bench: %s\n", std::string(loaded.status().message()).c_str());
      std::exit(1);
    }
    m = std::move(*loaded);
  } else {
    io::ModelConfig config = scale == "dinowm" ? io::DinoWmConfig(/*encoder_depth=*/1) : io::SmallConfig();
    m = std::move(
        *WorldModel::Create(std::shared_ptr<const io::ModelBundle>(io::MakeRandomModelBundle(config, 1))));
  }
  return *(models[scale] = std::move(m));
}

std::vector<int32_t> EvenSubset(int P, int S) {
  Rng rng(42);
  std::vector<int32_t> idx(P);
  for (int i = 0; i < P; ++i) idx[i] = i;
  for (int i = 0; i < S; ++i) std::swap(idx[i], idx[i + rng.UniformInt(P - i)]);
  idx.resize(S);
  std::sort(idx.begin(), idx.end());
  return idx;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The roofline: C (M x N) = A (M x K) B^T through the engine's Linear, as large as the predictor's GEMMs.
void BM_GemmPeak(benchmark::State& state) {
  const int64_t m = state.range(0), k = state.range(1), n = state.range(2);
  io::LinearWeights w{static_cast<int>(n), static_cast<int>(k), std::vector<float>(n * k, 0.01f), {}};
  std::vector<float> x(m * k, 0.5f), y(m * n);
  std::vector<double> times;
  for (auto _ : state) {
    auto t0 = std::chrono::steady_clock::now();
    Linear(Pool(), x.data(), m, k, w, y.data(), n);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    benchmark::DoNotOptimize(y.data());
  }
  const double gflops = 2.0 * m * k * n / Median(times) / 1e9;
  state.counters["GFLOP/s"] = gflops;
  g_peak_gflops = std::max(g_peak_gflops, gflops);
}

void BM_PredictorCall(benchmark::State& state, std::string name, std::string scale, double drop) {
  const WorldModel& model = Model(scale);
  const int P = model.num_patches(), D = model.token_width(), F = model.config().predictor.num_hist;
  const int S = std::max(1, static_cast<int>(std::lround(P * (1.0 - drop))));
  const int B = g_batch;
  std::vector<int32_t> idx = EvenSubset(P, S);
  std::vector<PredictorSample> samples;
  for (int b = 0; b < B; ++b) samples.push_back({static_cast<int64_t>(b) * F * S, F, S, idx.data(), nullptr});
  const int64_t rows = static_cast<int64_t>(B) * F * S;
  Rng rng(7);
  std::vector<float> input(rows * D);
  for (float& v : input) v = static_cast<float>(rng.Normal());
  std::vector<float> tokens(input.size());
  PredictorScratch scratch;
  std::vector<double> times;
  StageTimes stages;
  for (auto _ : state) {
    std::memcpy(tokens.data(), input.data(), input.size() * sizeof(float));
    auto t0 = std::chrono::steady_clock::now();
    model.predictor().Forward(samples, tokens.data(), rows, scratch, Pool(), &stages);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  const double flops = model.predictor().SampleFlops(F, S) * B;
  Measured m;
  m.seconds = Median(times);
  m.gflops = flops / m.seconds / 1e9;
  const double n = static_cast<double>(times.size());
  m.stages = {
      0, stages.qkv / n, stages.attention / n, stages.out_proj / n, stages.mlp / n, stages.norm_other / n};
  g_results[name] = m;
  state.counters["GFLOP/s"] = m.gflops;
  state.counters["tokens"] = static_cast<double>(F * S);
  state.counters["s/sample"] = m.seconds / B;
  if (g_peak_gflops > 0) state.counters["of_peak"] = m.gflops / g_peak_gflops;
}

void BM_Rollout(benchmark::State& state, std::string name, std::string scale, double drop) {
  const WorldModel& model = Model(scale);
  const io::ModelConfig& c = model.config();
  const int P = model.num_patches(), E = c.encoder.width, K = 100, H = 5, fsA = model.step_action_dim();
  const int S = std::max(1, static_cast<int>(std::lround(P * (1.0 - drop))));
  std::vector<int32_t> idx = EvenSubset(P, S);
  Rng rng(3);
  std::vector<float> hist(static_cast<size_t>(P) * E), goal(hist.size()), proprio(c.proprio.dim, 0.1f);
  for (float& v : hist) v = static_cast<float>(rng.Normal());
  for (float& v : goal) v = static_cast<float>(rng.Normal());
  std::vector<float> candidates(static_cast<size_t>(K) * H * fsA), costs(K);
  for (float& v : candidates) v = static_cast<float>(rng.Normal());
  RolloutContext ctx{1, hist.data(), proprio.data(), nullptr, goal.data(), proprio.data(), idx, -1.0f};
  RolloutProblem problem{ctx, K, H, candidates.data(), costs.data(), nullptr};
  RolloutScratch scratch;
  std::vector<double> times;
  RolloutStats stats;
  for (auto _ : state) {
    auto t0 = std::chrono::steady_clock::now();
    RunRollouts(model, std::span<const RolloutProblem>(&problem, 1), scratch, Pool(), &stats);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  double flops = 0;
  for (int t = 0; t < H; ++t)
    flops += K * model.predictor().SampleFlops(std::min(c.predictor.num_hist, 1 + t), S);
  Measured m;
  m.seconds = Median(times);
  m.gflops = flops / m.seconds / 1e9;
  const double n = static_cast<double>(times.size());
  m.stages = {0,
              stats.times.qkv / n,
              stats.times.attention / n,
              stats.times.out_proj / n,
              stats.times.mlp / n,
              stats.times.norm_other / n};
  g_results[name] = m;
  state.counters["GFLOP/s"] = m.gflops;
  if (g_peak_gflops > 0) state.counters["of_peak"] = m.gflops / g_peak_gflops;
}

// Noise-robust targets: each iteration times the roofline GEMM, the full-token call and the call at
// `drop`, back to back, so a disturbance hits all three; the medians of the per-iteration ratios are
// reported (fraction of peak of the full call, time at drop / time at full).
void BM_PredictorPaired(benchmark::State& state, double drop) {
  const WorldModel& model = Model("dinowm");
  const int P = model.num_patches(), D = model.token_width(), F = model.config().predictor.num_hist,
            B = g_batch;
  auto make = [&](int S, std::vector<int32_t>* idx, std::vector<PredictorSample>* samples) {
    *idx = EvenSubset(P, S);
    samples->clear();
    for (int b = 0; b < B; ++b)
      samples->push_back({static_cast<int64_t>(b) * F * S, F, S, idx->data(), nullptr});
  };
  const int S_full = P, S_drop = std::max(1, static_cast<int>(std::lround(P * (1.0 - drop))));
  std::vector<int32_t> idx_full, idx_drop;
  std::vector<PredictorSample> full, sparse;
  make(S_full, &idx_full, &full);
  make(S_drop, &idx_drop, &sparse);
  Rng rng(7);
  std::vector<float> input(static_cast<size_t>(B) * F * P * D), tokens(input.size());
  for (float& v : input) v = static_cast<float>(rng.Normal());
  io::LinearWeights w{3072, 404, std::vector<float>(3072 * 404, 0.01f), {}};
  std::vector<float> gx(4704 * 404, 0.5f), gy(4704 * 3072);
  PredictorScratch scratch;
  auto time = [](auto&& fn) {
    auto t0 = std::chrono::steady_clock::now();
    fn();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  std::vector<double> frac, ratio, t_full, t_drop, peaks;
  for (auto _ : state) {
    const double g = time([&] { Linear(Pool(), gx.data(), 4704, 404, w, gy.data(), 3072); });
    const double peak = 2.0 * 4704 * 404 * 3072 / g / 1e9;
    std::memcpy(tokens.data(), input.data(), static_cast<size_t>(B) * F * S_full * D * sizeof(float));
    const double a = time([&] {
      model.predictor().Forward(full, tokens.data(), static_cast<int64_t>(B) * F * S_full, scratch, Pool());
    });
    std::memcpy(tokens.data(), input.data(), static_cast<size_t>(B) * F * S_drop * D * sizeof(float));
    const double b = time([&] {
      model.predictor().Forward(sparse, tokens.data(), static_cast<int64_t>(B) * F * S_drop, scratch, Pool());
    });
    const double gflops = model.predictor().SampleFlops(F, S_full) * B / a / 1e9;
    frac.push_back(gflops / peak);
    ratio.push_back(b / a);
    t_full.push_back(a);
    t_drop.push_back(b);
    peaks.push_back(peak);
  }
  state.counters["full_of_peak"] = Median(frac);
  state.counters["drop_vs_full"] = Median(ratio);
  state.counters["full_s"] = Median(t_full);
  state.counters["drop_s"] = Median(t_drop);
  state.counters["peak_GFLOP/s"] = Median(peaks);
  std::printf(
      "paired drop %.1f: %zu iterations, median full-call fraction of peak %.3f (peak %.1f GFLOP/s), "
      "median time ratio %.3f (full %.3f s, drop %.3f s)\n",
      drop, frac.size(), Median(frac), Median(peaks), Median(ratio), Median(t_full), Median(t_drop));
}

void PrintSummary() {
  std::printf("\nSummary (threads %d, predictor batch %d, GEMM peak %.1f GFLOP/s)\n", g_threads, g_batch,
              g_peak_gflops);
  std::printf("%-44s %10s %8s %8s %8s | %6s %6s %6s %6s %6s\n", "benchmark", "median s", "vs full", "GFLOP/s",
              "of peak", "qkv", "attn", "out", "mlp", "other");
  for (const auto& [name, m] : g_results) {
    // The drop-0 entry of the same family is the baseline for "vs full".
    std::string base = name.substr(0, name.find("drop:")) + "drop:0.0";
    double vs = 0;
    for (const auto& [n2, m2] : g_results)
      if (n2.rfind(base, 0) == 0) vs = m.seconds / m2.seconds;
    const double total = m.stages.predictor_total();
    auto frac = [&](double v) { return total > 0 ? v / total : 0.0; };
    std::printf("%-44s %10.4f %8.3f %8.1f %8.3f | %6.3f %6.3f %6.3f %6.3f %6.3f\n", name.c_str(), m.seconds,
                vs, m.gflops, g_peak_gflops > 0 ? m.gflops / g_peak_gflops : 0.0, frac(m.stages.qkv),
                frac(m.stages.attention), frac(m.stages.out_proj), frac(m.stages.mlp),
                frac(m.stages.norm_other));
  }
}

}  // namespace
}  // namespace sparseplan

int main(int argc, char** argv) {
  using namespace sparseplan;
  bool rollout = false;
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf(
          "engine_bench: predictor and rollout speed vs this machine's GEMM roofline\n"
          "  --threads=N   compute threads (default 2)\n"
          "  --batch=B     samples per predictor call (default 8)\n"
          "  --bundle=DIR  DINO-WM-scale bundle to time (default: random weights)\n"
          "  --rollout     also time the K=100, H=5 rollouts (slow at DINO-WM scale)\n"
          "  plus Google Benchmark flags (--benchmark_filter=..., --benchmark_repetitions=...)\n");
      return 0;
    }
    if (a.rfind("--threads=", 0) == 0) {
      g_threads = std::stoi(a.substr(10));
    } else if (a.rfind("--batch=", 0) == 0) {
      g_batch = std::stoi(a.substr(8));
    } else if (a.rfind("--bundle=", 0) == 0) {
      g_bundle = a.substr(9);
    } else if (a == "--rollout") {
      rollout = true;
    } else {
      rest.push_back(argv[i]);
    }
  }
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());

  benchmark::RegisterBenchmark("GemmPeak", BM_GemmPeak)
      ->Args({4096, 1024, 1024})
      ->Args({4704, 404, 3072})
      ->Iterations(5)
      ->Unit(benchmark::kMillisecond);
  const double drops[] = {0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9};
  for (const char* scale : {"dinowm", "small"}) {
    for (double d : drops) {
      char name[96];
      std::snprintf(name, sizeof(name), "PredictorCall/%s/drop:%.1f", scale, d);
      benchmark::RegisterBenchmark(name, BM_PredictorCall, std::string(name), std::string(scale), d)
          ->Iterations(std::string(scale) == "dinowm" ? 5 : 50)
          ->Unit(benchmark::kMillisecond);
    }
  }
  benchmark::RegisterBenchmark("PredictorPaired/dinowm/drop:0.5", BM_PredictorPaired, 0.5)
      ->Iterations(9)
      ->Unit(benchmark::kMillisecond);
  for (const char* scale : {"small", "dinowm"}) {
    if (std::string(scale) == "dinowm" && !rollout) continue;
    for (double d : {0.0, 0.5}) {
      char name[96];
      std::snprintf(name, sizeof(name), "RolloutK100H5/%s/drop:%.1f", scale, d);
      benchmark::RegisterBenchmark(name, BM_Rollout, std::string(name), std::string(scale), d)
          ->Iterations(std::string(scale) == "dinowm" ? 1 : 5)
          ->Unit(benchmark::kMillisecond);
    }
  }
  benchmark::RunSpecifiedBenchmarks();
  PrintSummary();
  benchmark::Shutdown();
  return 0;
}
