// sparseplan-engine: runs the world-model engine in process, without the network.
//
//   sparseplan-engine demo [--preset small] [--bundle DIR] [--candidates 16] [--drop-ratio 0.5] ...
//       imagines K random candidate chunks from a synthetic observation, ranks them against a goal,
//       runs one MPC-CEM step, and prints the ranking and where the time went.
//   sparseplan-engine make-bundle --preset small --out DIR [--seed 1] [--visual-tokens patch|cls]
//                                 [--pos-embedding spatiotemporal|frame]
//       writes a random-weight bundle (model.json + weights.safetensors); --visual-tokens cls makes a
//       CLS-token baseline model (the predictor runs on the encoder's CLS token only).
//   sparseplan-engine inspect DIR
//       loads and validates a bundle and prints its architecture.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "cli/command_line.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/model/world_model.h"
#include "core/ops/rng.h"
#include "core/plan/mpc.h"
#include "core/plan/ranking.h"
#include "nlohmann/json.hpp"

namespace sparseplan {
namespace {

struct DemoFlags {
  std::string preset = "small";
  std::string bundle;
  std::string visual_tokens = "patch";  // for --preset models: patch or cls
  int candidates = 16;
  int horizon = 5;
  float drop_ratio = 0.5f;
  std::string selector = "random";
  int threads = 0;
  uint64_t seed = 1;
  int cem_samples = 100, cem_topk = 10, cem_iterations = 10;
  bool skip_cem = false;
  bool json = false;
};

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

absl::StatusOr<std::unique_ptr<WorldModel>> LoadOrMake(const std::string& bundle_dir,
                                                       const std::string& preset,
                                                       const std::string& visual_tokens, uint64_t seed) {
  if (!bundle_dir.empty()) return WorldModel::Load(bundle_dir);
  auto config = io::PresetConfig(preset);
  if (!config.ok()) return config.status();
  auto tokens = io::ParseVisualTokens(visual_tokens);
  if (!tokens.ok()) return tokens.status();
  config->predictor.visual_tokens = *tokens;
  return WorldModel::Create(std::shared_ptr<const io::ModelBundle>(io::MakeRandomModelBundle(*config, seed)));
}

// A synthetic scene: smooth colour gradients with a bright square whose position encodes the state.
std::vector<uint8_t> SyntheticFrame(int size, float x, float y) {
  std::vector<uint8_t> img(static_cast<size_t>(size) * size * 3);
  for (int r = 0; r < size; ++r) {
    for (int c = 0; c < size; ++c) {
      uint8_t* p = img.data() + (static_cast<size_t>(r) * size + c) * 3;
      p[0] = static_cast<uint8_t>(40 + 150 * c / size);
      p[1] = static_cast<uint8_t>(40 + 150 * r / size);
      p[2] = 90;
      const float dx = c - x * size, dy = r - y * size;
      if (dx * dx + dy * dy < size * size / 64.0f) p[0] = p[1] = p[2] = 250;
    }
  }
  return img;
}

nlohmann::json TimesJson(const StageTimes& t) {
  return {{"encoder_s", t.encoder},   {"qkv_s", t.qkv}, {"attention_s", t.attention},
          {"out_proj_s", t.out_proj}, {"mlp_s", t.mlp}, {"norm_other_s", t.norm_other}};
}

void PrintTimes(const char* title, const StageTimes& t, double total) {
  std::printf(
      "%s: %.3f s total | encoder %.3f  qkv %.3f  attention %.3f  out-proj %.3f  mlp %.3f  other %.3f\n",
      title, total, t.encoder, t.qkv, t.attention, t.out_proj, t.mlp, t.norm_other);
}

int RunDemo(const DemoFlags& f) {
  auto model_or = LoadOrMake(f.bundle, f.preset, f.visual_tokens, f.seed);
  if (!model_or.ok()) {
    std::cerr << "sparseplan-engine: " << model_or.status().message() << "\n";
    return 1;
  }
  const WorldModel& model = **model_or;
  const io::ModelConfig& c = model.config();
  ComputePool pool(f.threads > 0 ? f.threads : ComputePool::DefaultThreads());
  // P encoder patches; T visual tokens per frame in the world model (P, or 1 for a CLS-token model).
  const int size = c.encoder.image_size, P = c.num_patches(), T = c.predictor_tokens(),
            fsA = c.step_action_dim();

  // Encode the current observation and the goal.
  std::vector<uint8_t> obs = SyntheticFrame(size, 0.25f, 0.3f), goal = SyntheticFrame(size, 0.7f, 0.65f);
  ImageView views[2] = {{obs.data(), size, size, 3, 0}, {goal.data(), size, size, 3, 0}};
  EncoderOutput enc;
  StageTimes encode_times;
  auto t0 = std::chrono::steady_clock::now();
  if (absl::Status st = model.encoder().Encode(views, pool, &enc, &encode_times); !st.ok()) {
    std::cerr << "sparseplan-engine: " << st.message() << "\n";
    return 1;
  }
  const double encode_s = Seconds(t0);
  const int E = c.encoder.width;
  std::vector<float> proprio(c.proprio.dim, 0.0f), goal_proprio(c.proprio.dim, 0.5f);

  Rng rng(f.seed);
  TokenSelector selector(SelectorKind::kRandom, c.encoder.grid(), f.seed);
  absl::StatusOr<TokenSubset> subset = FullSubset(1);  // a CLS-token model: one token, nothing to drop
  if (!c.cls_tokens()) subset = selector.Select(f.drop_ratio);
  if (!subset.ok()) {
    std::cerr << "sparseplan-engine: " << subset.status().message() << "\n";
    return 2;
  }
  RolloutContext ctx;
  ctx.history_frames = 1;
  ctx.history_visual = model.PredictorVisual(enc, 0);
  ctx.history_proprio = proprio.data();
  ctx.goal_visual = model.PredictorVisual(enc, 1);
  ctx.goal_proprio = goal_proprio.data();
  ctx.subset = subset->indices;

  // Candidate chunks as a VLA would propose: random smooth directions in normalized action space.
  std::vector<float> candidates(static_cast<size_t>(f.candidates) * f.horizon * fsA);
  for (float& v : candidates) v = static_cast<float>(0.8 * rng.Normal());
  RolloutScratch scratch;
  t0 = std::chrono::steady_clock::now();
  auto ranked = RankCandidates(model, ctx, f.candidates, f.horizon, candidates.data(), scratch, pool);
  const double rank_s = Seconds(t0);
  if (!ranked.ok()) {
    std::cerr << "sparseplan-engine: " << ranked.status().message() << "\n";
    return 2;
  }

  nlohmann::json out = {{"model", c.name},
                        {"patches", P},
                        {"visual_tokens", io::VisualTokensName(c.predictor.visual_tokens)},
                        {"tokens_per_frame", T},
                        {"kept_tokens", subset->size()},
                        {"drop_ratio", subset->drop_ratio()},
                        {"threads", pool.num_threads()},
                        {"encode_s", encode_s}};
  out["rank"] = {{"candidates", f.candidates}, {"horizon", f.horizon},
                 {"seconds", rank_s},          {"order", ranked->order},
                 {"costs", ranked->costs},     {"stages", TimesJson(ranked->stats.times)}};

  if (!f.json) {
    std::printf(
        "model %s: P=%d patches, %s tokens (T=%d), E=%d, D=%d, predictor depth %d, %d heads x %d; %d "
        "threads\n",
        c.name.c_str(), P, io::VisualTokensName(c.predictor.visual_tokens), T, E, c.token_width(),
        c.predictor.depth, c.predictor.heads, c.predictor.dim_head, pool.num_threads());
    std::printf("encoded 2 frames (%dx%d) in %.4f s\n", size, size, encode_s);
    std::printf("ranked %d candidates x %d steps on %d of %d tokens (drop %.2f) in %.4f s\n", f.candidates,
                f.horizon, subset->size(), T, subset->drop_ratio(), rank_s);
    std::printf("  rank  candidate  cost\n");
    for (size_t i = 0; i < ranked->order.size() && i < 10; ++i) {
      std::printf("  %4zu  %9d  %.6f\n", i + 1, ranked->order[i], ranked->costs[ranked->order[i]]);
    }
    PrintTimes("rank stages", ranked->stats.times, rank_s);
  }

  if (!f.skip_cem) {
    MpcOptions mpc;
    mpc.cem = {f.horizon, f.cem_samples, f.cem_topk, f.cem_iterations, 1.0f, f.seed};
    mpc.drop_ratio = f.drop_ratio;
    auto kind = ParseSelectorKind(f.selector);
    if (!kind.ok()) {
      std::cerr << "sparseplan-engine: " << kind.status().message() << "\n";
      return 2;
    }
    mpc.selector = *kind;
    mpc.selector_seed = f.seed;
    auto planner = MpcPlanner::Create(model, mpc);
    if (!planner.ok()) {
      std::cerr << "sparseplan-engine: " << planner.status().message() << "\n";
      return 2;
    }
    std::vector<float> attention(P, 0.0f);
    for (int h = 0; h < c.encoder.heads; ++h)
      for (int p = 0; p < P; ++p) attention[p] += enc.cls_attention[static_cast<size_t>(h) * P + p];
    t0 = std::chrono::steady_clock::now();
    auto step = (*planner)->Step(ctx, attention, scratch, pool);
    const double cem_s = Seconds(t0);
    if (!step.ok()) {
      std::cerr << "sparseplan-engine: " << step.status().message() << "\n";
      return 2;
    }
    out["mpc_step"] = {
        {"samples", f.cem_samples},
        {"topk", f.cem_topk},
        {"iterations", f.cem_iterations},
        {"seconds", cem_s},
        {"best_costs", step->stats.predictor_calls ? nlohmann::json(step->best_cost) : nlohmann::json()},
        {"predictor_calls", step->stats.predictor_calls},
        {"tokens", step->stats.tokens},
        {"first_action", std::vector<float>(step->actions.begin(), step->actions.begin() + c.action.dim)},
        {"stages", TimesJson(step->stats.times)}};
    if (!f.json) {
      std::printf(
          "MPC-CEM step (%d samples, top %d, %d iterations, horizon %d, %s selector) in %.3f s: "
          "%lld predictor calls, %lld token rows, best cost %.6f\n",
          f.cem_samples, f.cem_topk, f.cem_iterations, f.horizon, f.selector.c_str(), cem_s,
          static_cast<long long>(step->stats.predictor_calls), static_cast<long long>(step->stats.tokens),
          step->best_cost);
      std::printf("  first action to execute: [");
      for (int a = 0; a < c.action.dim; ++a) std::printf("%s%.4f", a ? ", " : "", step->actions[a]);
      std::printf("]\n");
      PrintTimes("cem stages", step->stats.times, cem_s);
    }
  }
  if (f.json) std::cout << out.dump(2) << "\n";
  return 0;
}

int RunMakeBundle(const std::string& preset, const std::string& out_dir, uint64_t seed,
                  const std::string& visual_tokens, const std::string& pos_embedding) {
  auto config = io::PresetConfig(preset);
  if (!config.ok()) {
    std::cerr << "sparseplan-engine: " << config.status().message() << "\n";
    return 2;
  }
  auto tokens = io::ParseVisualTokens(visual_tokens);
  if (!tokens.ok()) {
    std::cerr << "sparseplan-engine: --visual-tokens: unknown '" << visual_tokens
              << "' (expected patch or cls)\n";
    return 2;
  }
  config->predictor.visual_tokens = *tokens;
  if (pos_embedding == "frame") {
    config->predictor.pos_embedding = io::PosEmbedding::kFrame;
  } else if (pos_embedding == "spatiotemporal") {
    config->predictor.pos_embedding = io::PosEmbedding::kSpatioTemporal;
  } else if (!pos_embedding.empty()) {
    std::cerr << "sparseplan-engine: --pos-embedding: unknown '" << pos_embedding
              << "' (expected spatiotemporal or frame)\n";
    return 2;
  }
  auto bundle = io::MakeRandomModelBundle(*config, seed);
  if (absl::Status st = io::WriteModelBundle(*bundle, out_dir); !st.ok()) {
    std::cerr << "sparseplan-engine: " << st.message() << "\n";
    return 1;
  }
  std::printf("wrote %s (%s, %s tokens, random weights, seed %llu)\n", out_dir.c_str(), preset.c_str(),
              io::VisualTokensName(config->predictor.visual_tokens), static_cast<unsigned long long>(seed));
  return 0;
}

int RunInspect(const std::string& dir) {
  auto bundle = io::LoadModelBundle(dir);
  if (!bundle.ok()) {
    std::cerr << "sparseplan-engine: " << bundle.status().message() << "\n";
    return 1;
  }
  std::cout << io::ModelConfigToJson((*bundle)->config);
  return 0;
}

}  // namespace
}  // namespace sparseplan

int main(int argc, char** argv) {
  using sparseplan::DemoFlags;
  CLI::App app{"sparseplan-engine: the world-model engine in process (no network)"};
  app.require_subcommand(1);

  DemoFlags demo;
  CLI::App* demo_cmd = app.add_subcommand("demo", "rank random candidate chunks and run one MPC-CEM step");
  demo_cmd->add_option("--preset", demo.preset, "architecture when no --bundle is given (small, dinowm)");
  demo_cmd->add_option("--bundle", demo.bundle, "load this model bundle folder instead of random weights");
  demo_cmd->add_option("--visual-tokens", demo.visual_tokens, "without --bundle: patch or cls tokens");
  demo_cmd->add_option("--candidates", demo.candidates, "K candidate chunks to rank")
      ->check(CLI::Range(1, 4096));
  demo_cmd->add_option("--horizon", demo.horizon, "H planned steps per chunk")->check(CLI::Range(1, 64));
  demo_cmd->add_option("--drop-ratio", demo.drop_ratio, "fraction of patch tokens dropped")
      ->check(CLI::Range(0.0, 0.99));
  demo_cmd->add_option("--selector", demo.selector,
                       "token selector for the MPC step (full, random, fixed, lhs, attention)");
  demo_cmd->add_option("--threads", demo.threads, "compute threads (0: all cores)")
      ->check(CLI::Range(0, 256));
  demo_cmd->add_option("--seed", demo.seed, "seed for weights, candidates, subsets and CEM");
  demo_cmd->add_option("--cem-samples", demo.cem_samples, "CEM samples per iteration")
      ->check(CLI::Range(2, 4096));
  demo_cmd->add_option("--cem-topk", demo.cem_topk, "CEM elites")->check(CLI::Range(1, 4096));
  demo_cmd->add_option("--cem-iterations", demo.cem_iterations, "CEM iterations")->check(CLI::Range(1, 100));
  demo_cmd->add_flag("--skip-cem", demo.skip_cem, "only rank, skip the MPC-CEM step");
  demo_cmd->add_flag("--json", demo.json, "print one JSON object instead of text");

  std::string preset = "small", out_dir;
  uint64_t seed = 1;
  CLI::App* make_cmd = app.add_subcommand("make-bundle", "write a random-weight model bundle");
  make_cmd->add_option("--preset", preset, "architecture (small, dinowm)");
  make_cmd->add_option("--out", out_dir, "output folder")->required();
  make_cmd->add_option("--seed", seed, "weight seed");
  std::string visual_tokens = "patch", pos_embedding;
  make_cmd->add_option(
      "--visual-tokens", visual_tokens,
      "world-model tokens: patch (P patch tokens per frame) or cls (the CLS-token baseline)");
  make_cmd->add_option("--pos-embedding", pos_embedding,
                       "predictor positional embedding: spatiotemporal or frame (default: the preset's)");

  std::string inspect_dir;
  CLI::App* inspect_cmd = app.add_subcommand("inspect", "validate a bundle and print its model.json");
  inspect_cmd->add_option("dir", inspect_dir, "bundle folder")->required();

  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-engine"))
    return *exit_status;
  if (*demo_cmd) return sparseplan::RunDemo(demo);
  if (*make_cmd) return sparseplan::RunMakeBundle(preset, out_dir, seed, visual_tokens, pos_embedding);
  if (*inspect_cmd) return sparseplan::RunInspect(inspect_dir);
  return 2;
}
