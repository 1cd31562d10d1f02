// sparseplan-batch-scaling: how the engine's cost per rollout job changes when N jobs share one
// RunRollouts call, the in-process upper bound of what continuous batching can gain (no network, no
// encoder, no queueing). Each job is one ranking pass of K candidates over H steps from a 1-frame
// history at the given drop ratio, like a loadgen Rank request.
//
//   sparseplan-batch-scaling [--bundle DIR] [--threads N] [--candidates K] [--horizon H]
//                            [--drop-ratio R] [--jobs 1,2,4,8,16] [--seconds S]
//
// RunRollouts decides how a call's candidates use the pool (side by side, or each operator split), as
// in the server's batcher. Also times the encoder per frame for 1..N frames per call.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "cli/command_line.h"
#include "core/imagine/token_subset.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/preprocess.h"
#include "core/model/rollout.h"
#include "core/model/vit_encoder.h"
#include "core/model/world_model.h"
#include "core/ops/rng.h"

namespace {

// Median milliseconds of fn over `seconds` of repeated calls, after one unmeasured warm-up call.
template <typename Fn>
double MedianMs(double seconds, Fn fn) {
  fn();
  std::vector<double> times;
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < seconds) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    times.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(times.begin(), times.end());
  return times[times.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  using namespace sparseplan;
  std::string bundle;
  int threads = 0, K = 2, H = 5;
  float drop = 0.5f;
  double seconds = 1.0;
  std::vector<int> jobs_list{1, 2, 4, 8, 16};
  CLI::App app{"sparseplan-batch-scaling: engine time per job vs jobs per RunRollouts call"};
  app.add_option("--bundle", bundle, "model bundle folder (default: random-weight small preset)");
  app.add_option("--threads", threads, "compute threads (0: all cores)");
  app.add_option("--candidates", K, "K candidates per job");
  app.add_option("--horizon", H, "H steps");
  app.add_option("--drop-ratio", drop, "token drop ratio");
  app.add_option("--jobs", jobs_list, "jobs per call to try")->delimiter(',');
  app.add_option("--seconds", seconds, "time per setting");
  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-batch-scaling"))
    return *exit_status;

  std::unique_ptr<WorldModel> model;
  if (bundle.empty()) {
    auto m = WorldModel::Create(
        std::shared_ptr<const io::ModelBundle>(io::MakeRandomModelBundle(io::SmallConfig(), 1)));
    if (!m.ok()) return 1;
    model = std::move(*m);
  } else {
    auto m = WorldModel::Load(bundle);
    if (!m.ok()) {
      std::fprintf(stderr, "%s\n", std::string(m.status().message()).c_str());
      return 1;
    }
    model = std::move(*m);
  }
  const io::ModelConfig& c = model->config();
  const int T = model->predictor_tokens(), E = c.encoder.width, Pd = c.proprio.dim,
            fsA = model->step_action_dim();
  ComputePool pool(threads > 0 ? threads : ComputePool::DefaultThreads());
  Rng rng(7);
  const int max_jobs = *std::max_element(jobs_list.begin(), jobs_list.end());
  std::vector<float> visual(static_cast<size_t>(T) * E), proprio(Pd, 0.1f), goal(static_cast<size_t>(T) * E),
      goal_p(Pd, 0.2f);
  for (float& v : visual) v = rng.Uniform() - 0.5f;
  for (float& v : goal) v = rng.Uniform() - 0.5f;
  TokenSubset subset = model->cls_tokens() ? FullSubset(1) : RandomSubset(T, KeptCount(T, drop), rng);
  std::vector<std::vector<float>> candidates(max_jobs), costs(max_jobs);
  std::vector<RolloutProblem> problems(max_jobs);
  for (int j = 0; j < max_jobs; ++j) {
    candidates[j].resize(static_cast<size_t>(K) * H * fsA);
    for (float& v : candidates[j]) v = rng.Uniform() * 2 - 1;
    costs[j].resize(K);
    RolloutContext ctx;
    ctx.history_frames = 1;
    ctx.history_visual = visual.data();
    ctx.history_proprio = proprio.data();
    ctx.goal_visual = goal.data();
    ctx.goal_proprio = goal_p.data();
    ctx.subset = subset.indices;
    problems[j] = {ctx, K, H, candidates[j].data(), costs[j].data(), nullptr};
  }
  std::printf("model %s: T %d, S %zu, K %d, H %d, threads %d\n", c.name.c_str(), T, subset.indices.size(), K,
              H, pool.num_threads());
  std::printf("%6s %12s %12s %12s\n", "jobs", "ms/call", "ms/job", "vs 1 job");
  RolloutScratch scratch;
  double single = 0;
  for (int n : jobs_list) {
    const std::span<const RolloutProblem> batch(problems.data(), n);
    const double median = MedianMs(seconds, [&] { RunRollouts(*model, batch, scratch, pool); });
    if (single == 0) single = median / n;
    std::printf("%6d %12.3f %12.3f %11.2fx\n", n, median, median / n, single / (median / n));
  }
  // The encoder the way the server runs it (on the request's thread, one-thread pool): time per frame
  // when N frames share one Encode call.
  std::printf("\nencoder, one thread: %6s %12s %12s\n", "frames", "ms/call", "ms/frame");
  const int size = c.encoder.image_size;
  std::vector<uint8_t> pixels(static_cast<size_t>(size) * size * 3);
  for (auto& p : pixels) p = static_cast<uint8_t>(rng.UniformInt(256));
  ComputePool inline_pool(1);
  for (int n : jobs_list) {
    std::vector<ImageView> views(n, ImageView{pixels.data(), size, size, 3, 0});
    EncoderOutput out;
    const double median = MedianMs(seconds, [&] { (void)model->encoder().Encode(views, inline_pool, &out); });
    std::printf("                     %6d %12.3f %12.3f\n", n, median, median / n);
  }
  return 0;
}
