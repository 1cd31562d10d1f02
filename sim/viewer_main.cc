// sparseplan-viewer: renders an episode as a PNG contact sheet or an MP4, either from a dataset or from
// a live rollout of an env with its random or expert policy.
//
//   sparseplan-viewer --env pusht --steps 120 --every 20 --out pusht.png
//   sparseplan-viewer --dataset data/pointmaze --episode 3 --out ep3.mp4
#include <iostream>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/match.h"
#include "cli/command_line.h"
#include "cli/installed_data.h"
#include "sim/dataset_reader.h"
#include "sim/env_registry.h"
#include "sim/episode_viewer.h"
#include "sim/policy.h"
#include "sim/random.h"

namespace {

using sparseplan::sim::Frame;

struct ViewerFlags {
  std::string env = "pointmaze";
  std::string variant;
  std::string policy;
  std::string dataset;
  int64_t episode = 0;
  int steps = 100;
  int every = 10;
  int size = 224;
  int columns = 4;
  uint64_t seed = 0;
  sparseplan::sim::ExpertOptions expert{.action_noise = 0.0};
  double fps = 10;
  std::string assets;
  std::string out;
};

absl::Status FromRollout(const ViewerFlags& f, std::vector<Frame>* frames, std::vector<int>* steps) {
  sparseplan::sim::EnvOptions options;
  options.image_size = f.size;
  options.variant = f.variant;
  options.assets_dir = f.assets;
  absl::StatusOr<std::unique_ptr<sparseplan::sim::Env>> env = sparseplan::sim::MakeEnv(f.env, options);
  if (!env.ok()) return env.status();
  absl::StatusOr<std::unique_ptr<sparseplan::sim::Policy>> policy =
      sparseplan::sim::MakeDatasetPolicy(f.env, f.policy, f.expert);
  if (!policy.ok()) return policy.status();
  absl::StatusOr<sparseplan::sim::Observation> obs = (*env)->Reset(f.seed);
  if (!obs.ok()) return obs.status();
  (*policy)->Begin(**env, sparseplan::sim::MixSeed(f.seed, 1));
  for (int t = 0; t <= f.steps; ++t) {
    if (t % f.every == 0) {
      frames->push_back(obs->rgb);
      steps->push_back(t);
    }
    if (t == f.steps) break;
    obs = (*env)->Step((*policy)->Act(**env));
    if (!obs.ok()) return obs.status();
  }
  return absl::OkStatus();
}

absl::Status FromDataset(const ViewerFlags& f, std::vector<Frame>* frames, std::vector<int>* steps,
                         int* size) {
  sparseplan::sim::DatasetReaderOptions ro;
  ro.num_hist = 0;
  ro.frameskip = 1;  // one-frame windows: window (episode, t) is frame t
  absl::StatusOr<std::unique_ptr<sparseplan::sim::DatasetReader>> reader =
      sparseplan::sim::DatasetReader::Open(f.dataset, ro);
  if (!reader.ok()) return reader.status();
  *size = (*reader)->info().image_size;
  sparseplan::sim::Window w;
  for (int64_t i = 0; i < (*reader)->num_windows(); ++i) {
    (*reader)->ReadWindow(i, &w);
    if (w.episode != f.episode || w.start % f.every != 0 || w.start > f.steps) continue;
    frames->push_back(w.frames);
    steps->push_back(static_cast<int>(w.start));
  }
  if (frames->empty()) return absl::NotFoundError("the dataset has no episode " + std::to_string(f.episode));
  return absl::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  ViewerFlags f;
  CLI::App app{"Render an episode (live rollout or dataset) as a PNG contact sheet or an MP4."};
  app.add_option("--env", f.env, "Environment for a live rollout")->capture_default_str();
  app.add_option("--variant", f.variant,
                 "Env layout variant (pointmaze: umaze, medium; wall: reference, random-door)");
  app.add_option("--policy", f.policy,
                 "random, walk (heading walk) or expert (default: the env's dataset policy)");
  app.add_option("--noise", f.expert.action_noise, "Expert action noise")->capture_default_str();
  app.add_option("--expert-max-step", f.expert.max_step, "Expert's largest pusher target offset per step")
      ->capture_default_str();
  app.add_option("--seed", f.seed, "Episode seed")->capture_default_str();
  app.add_option("--dataset", f.dataset, "Read the episode from this dataset instead of simulating");
  app.add_option("--episode", f.episode, "Episode index in the dataset")->capture_default_str();
  app.add_option("--steps", f.steps, "Last step to show")->capture_default_str();
  app.add_option("--every", f.every, "Show every k-th step (contact sheet; 1 for videos)")
      ->capture_default_str();
  app.add_option("--size", f.size, "Frame size for live rollouts")->capture_default_str();
  app.add_option("--columns", f.columns, "Contact sheet columns")->capture_default_str();
  app.add_option("--fps", f.fps, "Video frame rate")->capture_default_str();
  app.add_option(
      "--assets", f.assets,
      "MJCF folder (default: $SPARSEPLAN_SIM_ASSETS, else the installed copy, else the source tree's)");
  app.add_option("--out", f.out, "Output .png (contact sheet) or .mp4 (video)")->required();
  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-viewer"))
    return *exit_status;
  if (f.every <= 0 || f.steps < 0) {
    std::cerr << "sparseplan-viewer: --every must be > 0 and --steps >= 0\n";
    return 2;
  }
  f.assets = sparseplan::cli::SimAssetsDir(f.assets);
  std::vector<Frame> frames;
  std::vector<int> steps;
  int size = f.size;
  absl::Status status =
      f.dataset.empty() ? FromRollout(f, &frames, &steps) : FromDataset(f, &frames, &steps, &size);
  if (status.ok()) {
    if (absl::EndsWith(f.out, ".mp4")) {
      status = sparseplan::sim::WriteVideo(frames, size, f.fps, f.out);
    } else {
      sparseplan::sim::ContactSheetOptions sheet;
      sheet.columns = f.columns;
      status = sparseplan::sim::WriteContactSheet(frames, steps, size, f.out, sheet);
    }
  }
  if (!status.ok()) {
    std::cerr << "sparseplan-viewer: " << status.message() << "\n";
    return 1;
  }
  std::cerr << f.out << ": " << frames.size() << " frames\n";
  return 0;
}
