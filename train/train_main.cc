// sparseplan-train: trains the embedded world models (see train/ and models/README.md).
//
//   sparseplan-train encoder   --data DATASET --out RUN [--image-size 64 --patch 8 --width 32 ...]
//       masked-autoencoder pre-training of the ViT encoder on the dataset's frames (no labels).
//   sparseplan-train cache     --data DATASET [--data DATASET ...] --encoder RUN --out CACHE.safetensors
//       encodes every frame once with the frozen encoder (several datasets: their episodes in order).
//   sparseplan-train predictor --cache CACHE --encoder RUN --out RUN2 --mode grouped|full|cls [...]
//       trains the predictor and exports the engine bundle to RUN2/bundle.
//   sparseplan-train validate  --cache CACHE --bundle NAME=DIR [--bundle NAME=DIR ...] [--out REPORT]
//       next-frame error of the kept tokens at drop ratios 0..0.9, models side by side.
//
// Every command resumes where it stopped when rerun with the same flags (checkpoints in the out folder).
#include <torch/torch.h>

#include <cstdio>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/command_line.h"
#include "nlohmann/json.hpp"
#include "train/encoder_training.h"
#include "train/feature_cache.h"
#include "train/predictor_training.h"
#include "train/training_common.h"
#include "train/validation.h"

namespace sparseplan::train {
namespace {

// The row of `rows` at `drop_ratio`, or nullptr (CLS bundles report drop ratio 0 only).
const ValidationRow* RowAt(const std::vector<ValidationRow>& rows, double drop_ratio) {
  for (const auto& row : rows) {
    if (std::abs(row.drop_ratio - drop_ratio) < 1e-9) return &row;
  }
  return nullptr;
}

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "sparseplan-train: %s\n", std::string(status.message()).c_str());
  return status.code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
}

int Run(int argc, char** argv) {
  CLI::App app{"sparseplan-train: trains encoders and world models for sparseplan (libtorch, CPU)"};
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("--threads", threads, "compute threads, torch's and OpenBLAS's (0: all cores)");

  EncoderTrainOptions enc;
  enc.encoder.image_size = 64;
  enc.encoder.patch_size = 8;
  enc.encoder.width = 32;
  enc.encoder.depth = 4;
  enc.encoder.heads = 4;
  enc.encoder.mlp_width = 128;
  CLI::App* encoder =
      app.add_subcommand("encoder", "MAE pre-training of the ViT encoder on a dataset's frames");
  encoder->add_option("--data", enc.data_dir, "dataset folder (sparseplan-datagen)")->required();
  encoder->add_option("--out", enc.out_dir, "run folder (encoder.json, encoder.safetensors, checkpoint)")
      ->required();
  encoder->add_option("--image-size", enc.encoder.image_size, "input side in pixels")->capture_default_str();
  encoder->add_option("--patch", enc.encoder.patch_size, "patch side in pixels")->capture_default_str();
  encoder->add_option("--width", enc.encoder.width, "token width E")->capture_default_str();
  encoder->add_option("--depth", enc.encoder.depth, "blocks")->capture_default_str();
  encoder->add_option("--heads", enc.encoder.heads, "attention heads")->capture_default_str();
  encoder->add_option("--mlp", enc.encoder.mlp_width, "MLP width")->capture_default_str();
  encoder->add_option("--mask-ratio", enc.mae.mask_ratio, "fraction of patches hidden")
      ->capture_default_str();
  encoder->add_option("--decoder-width", enc.mae.decoder_width, "MAE decoder width")->capture_default_str();
  encoder->add_option("--decoder-depth", enc.mae.decoder_depth, "MAE decoder blocks")->capture_default_str();
  encoder->add_option("--steps", enc.steps, "optimizer steps")->capture_default_str();
  encoder->add_option("--batch", enc.batch, "frames per step")->capture_default_str();
  encoder->add_option("--lr", enc.lr, "peak learning rate (warmup + cosine)")->capture_default_str();
  encoder->add_option("--warmup", enc.warmup, "warmup steps")->capture_default_str();
  encoder->add_option("--weight-decay", enc.weight_decay, "AdamW weight decay")->capture_default_str();
  encoder->add_option("--seed", enc.seed, "seed (batches, masks, init)")->capture_default_str();
  encoder->add_option("--checkpoint-every", enc.checkpoint_every, "steps between checkpoints")
      ->capture_default_str();
  encoder->add_option("--bf16", enc.bf16, "bfloat16 autocast for matrix products")->capture_default_str();
  encoder->add_option("--stop-after", enc.stop_after,
                      "stop after N steps of this run (checkpointed; rerun resumes)");

  std::vector<std::string> cache_data;
  std::string cache_encoder, cache_out;
  int cache_batch = 256;
  CLI::App* cache = app.add_subcommand("cache", "encode a dataset once with a frozen encoder");
  cache
      ->add_option(
          "--data", cache_data,
          "dataset folder; repeat to cache several datasets of one env together (episodes in order: the "
          "last one's last episodes are held out)")
      ->required();
  cache->add_option("--encoder", cache_encoder, "encoder run folder")->required();
  cache->add_option("--out", cache_out, "cache file (.safetensors)")->required();
  cache->add_option("--batch", cache_batch, "frames per encoder call")->capture_default_str();

  PredictorTrainOptions pred;
  pred.predictor.depth = 3;
  pred.predictor.heads = 4;
  pred.predictor.dim_head = 16;
  pred.predictor.mlp_width = 128;
  std::string mode = "grouped", pos = "spatiotemporal";
  CLI::App* predictor =
      app.add_subcommand("predictor", "train a predictor on a feature cache and export the bundle");
  predictor->add_option("--cache", pred.cache_path, "feature cache file")->required();
  predictor->add_option("--encoder", pred.encoder_dir, "encoder run folder of the cache")->required();
  predictor->add_option("--out", pred.out_dir, "run folder (checkpoint, log, bundle/)")->required();
  predictor->add_option("--name", pred.name, "model name in model.json")->capture_default_str();
  predictor->add_option("--mode", mode, "grouped (randomized grouped attention), full or cls")
      ->capture_default_str();
  predictor->add_option("--pos", pos, "positional embedding: spatiotemporal or frame")->capture_default_str();
  predictor->add_option("--depth", pred.predictor.depth, "blocks")->capture_default_str();
  predictor->add_option("--heads", pred.predictor.heads, "attention heads")->capture_default_str();
  predictor->add_option("--dim-head", pred.predictor.dim_head, "width per head")->capture_default_str();
  predictor->add_option("--mlp", pred.predictor.mlp_width, "MLP width")->capture_default_str();
  predictor->add_option("--num-hist", pred.predictor.num_hist, "history frames")->capture_default_str();
  predictor->add_option("--frameskip", pred.frameskip, "env steps per frame (0: the dataset's)")
      ->capture_default_str();
  predictor->add_option("--alpha", pred.alpha, "proprio weight in the bundle's objective")
      ->capture_default_str();
  predictor
      ->add_option("--rollout", pred.rollout,
                   "loss terms per window: 1 teacher-forced; R > 1 adds R - 1 steps fed the model's own "
                   "predictions, as planning rolls out")
      ->capture_default_str();
  predictor
      ->add_option("--change-weight", pred.change_weight,
                   "extra loss weight of the tokens that change between frames (0: plain MSE); held-out "
                   "losses stay plain")
      ->capture_default_str();
  predictor->add_option("--steps", pred.steps, "optimizer steps")->capture_default_str();
  predictor->add_option("--batch", pred.batch, "windows per step")->capture_default_str();
  predictor->add_option("--lr", pred.lr, "peak learning rate (warmup + cosine)")->capture_default_str();
  predictor->add_option("--warmup", pred.warmup, "warmup steps")->capture_default_str();
  predictor->add_option("--weight-decay", pred.weight_decay, "AdamW weight decay")->capture_default_str();
  predictor->add_option("--dropout", pred.dropout, "dropout (DINO-WM: 0.1)")->capture_default_str();
  predictor->add_option("--val-fraction", pred.val_fraction, "held-out fraction of episodes")
      ->capture_default_str();
  predictor->add_option("--seed", pred.seed, "seed")->capture_default_str();
  predictor->add_option("--checkpoint-every", pred.checkpoint_every, "steps between checkpoints")
      ->capture_default_str();
  predictor->add_option("--eval-every", pred.eval_every, "steps between held-out losses")
      ->capture_default_str();
  predictor->add_option("--bf16", pred.bf16, "bfloat16 autocast for matrix products")->capture_default_str();
  predictor->add_option("--stop-after", pred.stop_after,
                        "stop after N steps of this run (checkpointed; rerun resumes)");
  predictor->add_option(
      "--init", pred.init_bundle,
      "bundle folder (same architecture and encoder), or a predictor run's checkpoint.safetensors, "
      "whose predictor starts this run (continued training with a fresh optimizer and schedule)");

  std::string val_cache, val_out;
  std::vector<std::string> val_bundles;
  ValidationOptions val;
  CLI::App* validate =
      app.add_subcommand("validate", "next-frame error of kept tokens at drop ratios 0..0.9");
  validate->add_option("--cache", val_cache, "feature cache of held-out data (the training cache)")
      ->required();
  validate->add_option("--bundle", val_bundles, "NAME=DIR of a bundle; repeat to compare")->required();
  validate->add_option("--windows", val.windows, "held-out windows per ratio")->capture_default_str();
  validate->add_option("--val-fraction", val.val_fraction, "held-out fraction (as in training)")
      ->capture_default_str();
  validate->add_option("--seed", val.seed, "subset seed")->capture_default_str();
  validate
      ->add_option("--rollout-steps", val.rollout_steps,
                   "open-loop horizon of the second error table (0: teacher-forced only)")
      ->capture_default_str();
  validate->add_flag(
      "--shuffle-actions", val.shuffle_actions,
      "diagnostic: give each window another window's actions (how much the predictor uses them)");
  validate->add_option("--out", val_out, "also write the report as JSON here");

  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-train"))
    return *exit_status;
  if (threads > 0) sparseplan::train::SetComputeThreads(threads);

  if (*encoder) {
    auto s = TrainEncoder(enc);
    return s.ok() ? 0 : Fail(s.status());
  }
  if (*cache) {
    if (auto s = BuildFeatureCache(cache_data, cache_encoder, cache_out, cache_batch); !s.ok())
      return Fail(s);
    return 0;
  }
  if (*predictor) {
    auto m = ParseAttentionMode(mode);
    if (!m.ok()) return Fail(m.status());
    pred.mode = *m;
    if (pos == "spatiotemporal") {
      pred.predictor.pos_embedding = io::PosEmbedding::kSpatioTemporal;
    } else if (pos == "frame") {
      pred.predictor.pos_embedding = io::PosEmbedding::kFrame;
    } else {
      return Fail(absl::InvalidArgumentError("--pos: expected spatiotemporal or frame"));
    }
    auto s = TrainPredictor(pred);
    return s.ok() ? 0 : Fail(s.status());
  }
  // validate
  auto data = LoadFeatureCache(val_cache);
  if (!data.ok()) return Fail(data.status());
  nlohmann::json report = nlohmann::json::object();
  std::vector<std::pair<std::string, std::vector<ValidationRow>>> results;
  for (const std::string& spec : val_bundles) {
    const size_t eq = spec.find('=');
    if (eq == std::string::npos || eq == 0) {
      return Fail(absl::InvalidArgumentError(absl::StrFormat("--bundle: expected NAME=DIR, got '%s'", spec)));
    }
    auto rows = ValidateBundle(spec.substr(eq + 1), *data, val);
    if (!rows.ok()) return Fail(rows.status());
    results.emplace_back(spec.substr(0, eq), *rows);
  }
  // One Markdown table: per bundle, `header(name)` column titles and `cells(row)` (or a dash each).
  auto table = [&](const std::function<std::vector<std::string>(const std::string&)>& header,
                   const std::function<std::vector<std::string>(const ValidationRow&)>& cells,
                   const std::string& tail_header = "", bool tail_copy = false) {
    std::string head = "| drop ratio | kept |", rule = "|---|---|";
    for (auto& [name, rows] : results) {
      for (const std::string& h : header(name)) {
        absl::StrAppend(&head, " ", h, " |");
        absl::StrAppend(&rule, "---|");
      }
    }
    if (!tail_header.empty()) {
      absl::StrAppend(&head, " ", tail_header, " |");
      absl::StrAppend(&rule, "---|");
    }
    std::printf("%s\n%s\n", head.c_str(), rule.c_str());
    for (size_t r = 0; r < results.front().second.size(); ++r) {
      const ValidationRow& first = results.front().second[r];
      std::string line = absl::StrFormat("| %.1f | %d |", first.drop_ratio, first.kept);
      for (auto& [name, rows] : results) {
        const ValidationRow* match = RowAt(rows, first.drop_ratio);
        const size_t n = header(name).size();
        for (size_t c = 0; c < n; ++c) absl::StrAppend(&line, " ", match ? cells(*match)[c] : "-", " |");
      }
      if (tail_copy) absl::StrAppend(&line, absl::StrFormat(" %.4f |", first.copy));
      std::printf("%s\n", line.c_str());
    }
  };
  auto f4 = [](double v) { return absl::StrFormat("%.4f", v); };
  table([](const std::string& name) { return std::vector<std::string>{name}; },
        [&](const ValidationRow& m) { return std::vector<std::string>{f4(m.error)}; }, "copy-last-frame",
        true);
  // The same on the tokens that change between frames (the agent, moved objects), against copying.
  std::printf("\nChanged tokens only (normalized L2 error; copy = predict no change):\n\n");
  table(
      [](const std::string& name) {
        return std::vector<std::string>{name, name + " copy", name + " changed share"};
      },
      [&](const ValidationRow& m) {
        return std::vector<std::string>{f4(m.changed_error), f4(m.changed_copy),
                                        absl::StrFormat("%.3f", m.changed_fraction)};
      });
  if (val.rollout_steps > 0) {
    std::printf(
        "\nOpen loop, %d steps fed the model's own predictions (the H-th frame; copy = the last observed "
        "frame):\n\n",
        val.rollout_steps);
    table(
        [](const std::string& name) {
          return std::vector<std::string>{
              name, "copy", name + " changed", "changed copy", name + " proprio", "proprio copy"};
        },
        [&](const ValidationRow& m) {
          return std::vector<std::string>{f4(m.rollout_error),         f4(m.rollout_copy),
                                          f4(m.rollout_changed_error), f4(m.rollout_changed_copy),
                                          f4(m.rollout_proprio_error), f4(m.rollout_proprio_copy)};
        });
  }
  for (auto& [name, rows] : results) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& row : rows) {
      list.push_back({{"drop_ratio", row.drop_ratio},
                      {"kept", row.kept},
                      {"error", row.error},
                      {"copy", row.copy},
                      {"changed_error", row.changed_error},
                      {"changed_copy", row.changed_copy},
                      {"changed_fraction", row.changed_fraction}});
      if (val.rollout_steps > 0) {
        list.back()["rollout_steps"] = val.rollout_steps;
        list.back()["rollout_error"] = row.rollout_error;
        list.back()["rollout_copy"] = row.rollout_copy;
        list.back()["rollout_changed_error"] = row.rollout_changed_error;
        list.back()["rollout_changed_copy"] = row.rollout_changed_copy;
        list.back()["rollout_proprio_error"] = row.rollout_proprio_error;
        list.back()["rollout_proprio_copy"] = row.rollout_proprio_copy;
      }
    }
    report[name] = list;
  }
  if (!val_out.empty()) {
    std::ofstream out(val_out);
    out << report.dump(2) << "\n";
  }
  return 0;
}

}  // namespace
}  // namespace sparseplan::train

int main(int argc, char** argv) {
  try {
    return sparseplan::train::Run(argc, argv);
  } catch (const c10::Error& e) {
    std::fprintf(stderr, "sparseplan-train: libtorch error: %s\n", e.what_without_backtrace());
    return 1;
  }
}
