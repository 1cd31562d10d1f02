// sparseplan-datagen: writes a trajectory dataset for one simulated env, or verifies one (--verify).
//
//   sparseplan-datagen --env pointmaze --episodes 2000 --steps 100 --size 224 --out data/pointmaze
//   sparseplan-datagen --verify --out data/pointmaze
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>

#include "CLI/CLI.hpp"
#include "cli/command_line.h"
#include "cli/installed_data.h"
#include "nlohmann/json.hpp"
#include "sim/datagen.h"
#include "sim/dataset_reader.h"
#include "sim/env_registry.h"

namespace {

using Clock = std::chrono::steady_clock;

// A one-line progress bar on stderr, drawn only when stderr is a terminal.
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : enabled_(enabled), start_(Clock::now()) {}
  void Update(int64_t done, int64_t total) {
    if (!enabled_ || total <= 0) return;
    const double seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    const double rate = seconds > 0 ? done / seconds : 0;
    const int width = 30;
    const int filled = static_cast<int>(width * done / total);
    std::fprintf(stderr, "\r[%s%s] %lld/%lld episodes  %.1f ep/s  ETA %.0fs   ",
                 std::string(filled, '#').c_str(), std::string(width - filled, ' ').c_str(),
                 static_cast<long long>(done), static_cast<long long>(total), rate,
                 rate > 0 ? (total - done) / rate : 0.0);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  bool enabled_;
  Clock::time_point start_;
};

int Verify(const std::string& dir, bool json) {
  const sparseplan::sim::VerifyReport report = sparseplan::sim::VerifyDataset(dir);
  if (json) {
    std::cout << nlohmann::json{{"dir", dir},
                                {"ok", report.problems.empty()},
                                {"shards_checked", report.shards_checked},
                                {"episodes", report.episodes},
                                {"steps", report.steps},
                                {"problems", report.problems}}
                     .dump()
              << "\n";
  } else {
    for (const std::string& p : report.problems) std::cerr << "error: " << p << "\n";
    std::cerr << dir << ": " << report.shards_checked << " shards, " << report.episodes << " episodes, "
              << report.steps << " steps: " << (report.problems.empty() ? "OK" : "FAILED") << "\n";
  }
  return report.problems.empty() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  sparseplan::sim::DatagenOptions options;
  bool verify = false, json = false, quiet = false;
  CLI::App app{
      "Generate (or verify) a dataset of simulated trajectories: sharded safetensors + dataset.json."};
  app.add_option("--env", options.env, "Environment: pointmaze, wall, pusht, blockpush")
      ->capture_default_str();
  app.add_option("--variant", options.variant,
                 "Env layout variant (pointmaze: umaze, medium; wall: reference, random-door)");
  app.add_option("--out", options.out_dir, "Output folder (resumed if it holds a partial dataset)")
      ->required();
  app.add_option("--episodes", options.episodes, "Number of trajectories")->capture_default_str();
  app.add_option("--steps", options.steps, "Env steps per trajectory")->capture_default_str();
  app.add_option("--episodes-per-shard", options.episodes_per_shard,
                 "Episodes per shard (0: ~256 MiB shards)")
      ->capture_default_str();
  app.add_option("--size", options.image_size, "Frame size in pixels (square)")->capture_default_str();
  app.add_option("--frameskip", options.frameskip, "Training frameskip recorded in dataset.json")
      ->capture_default_str();
  app.add_option("--seed", options.seed, "Dataset seed")->capture_default_str();
  app.add_option("--threads", options.threads, "Worker threads (0: all cores)")->capture_default_str();
  app.add_option("--policy", options.policy,
                 "random, walk (heading walk) or expert (default: random for pointmaze, walk for wall, "
                 "expert for pusht and blockpush)");
  app.add_option("--noise", options.expert.action_noise, "Expert action noise std (action units)")
      ->capture_default_str();
  app.add_option("--expert-max-step", options.expert.max_step,
                 "Expert's largest pusher target offset per step (table units, 1 = 100 px)")
      ->capture_default_str();
  app.add_option(
      "--assets", options.assets_dir,
      "MJCF folder (default: $SPARSEPLAN_SIM_ASSETS, else the installed copy, else the source tree's)");
  app.add_flag("--verify", verify, "Only re-read and check every shard of --out");
  app.add_flag("--json", json, "Print a machine-readable summary on stdout");
  app.add_flag("--quiet", quiet, "No progress bar");
  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-datagen"))
    return *exit_status;

  if (verify) return Verify(options.out_dir, json);
  options.assets_dir = sparseplan::cli::SimAssetsDir(options.assets_dir);
  ProgressBar bar(!quiet && isatty(STDERR_FILENO));
  options.progress = [&bar](int64_t done, int64_t total) { bar.Update(done, total); };
  const Clock::time_point start = Clock::now();
  absl::StatusOr<sparseplan::sim::DatagenResult> result = sparseplan::sim::RunDatagen(options);
  if (!result.ok()) {
    std::cerr << "sparseplan-datagen: " << result.status().message() << "\n";
    return 1;
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  if (json) {
    std::cout << nlohmann::json{{"dir", options.out_dir},
                                {"env", options.env},
                                {"shards_written", result->shards_written},
                                {"shards_reused", result->shards_reused},
                                {"steps", result->steps},
                                {"seconds", seconds}}
                     .dump()
              << "\n";
  } else if (!quiet) {
    std::cerr << options.out_dir << ": " << result->shards_written << " shards written, "
              << result->shards_reused << " reused, " << result->steps << " steps in " << seconds << " s\n";
  }
  return 0;
}
