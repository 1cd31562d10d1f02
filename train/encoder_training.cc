#include "train/encoder_training.h"

#include <algorithm>
#include <filesystem>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "train/adamw.h"
#include "train/bundle_export.h"
#include "train/dataset_frames.h"
#include "train/progress.h"
#include "train/training_common.h"
#include "train/vit_model.h"

namespace sparseplan::train {
namespace {

// The model.json of an encoder run: encoder part trained here, statistics from the dataset.
io::ModelConfig EncoderRunConfig(const EncoderTrainOptions& o, const sim::DatasetInfo& info) {
  io::ModelConfig c;
  c.name = "encoder";
  c.encoder = o.encoder;
  c.encoder.pos_embed_grid = o.encoder.grid();
  c.frameskip = info.frameskip;
  c.action.dim = info.action_dim;
  c.proprio.dim = info.proprio_dim;
  auto stats = [](const std::vector<double>& v, bool is_std) {
    std::vector<float> out;
    for (double x : v) out.push_back(is_std ? static_cast<float>(x > 1e-6 ? x : 1.0) : static_cast<float>(x));
    return out;
  };
  c.action.mean = stats(info.action_mean, false);
  c.action.std = stats(info.action_std, true);
  c.proprio.mean = stats(info.proprio_mean, false);
  c.proprio.std = stats(info.proprio_std, true);
  c.action.low.assign(info.action_dim, -1.0f);
  c.action.high.assign(info.action_dim, 1.0f);
  return c;
}

std::string CheckOptions(const EncoderTrainOptions& o) {
  std::vector<std::string> problems;
  if (o.data_dir.empty()) problems.push_back("--data: required");
  if (o.out_dir.empty()) problems.push_back("--out: required");
  for (auto [name, v] : {std::pair{"--steps", double(o.steps)},
                         {"--batch", double(o.batch)},
                         {"--lr", o.lr},
                         {"--image-size", double(o.encoder.image_size)},
                         {"--patch", double(o.encoder.patch_size)},
                         {"--width", double(o.encoder.width)},
                         {"--depth", double(o.encoder.depth)},
                         {"--heads", double(o.encoder.heads)},
                         {"--mlp", double(o.encoder.mlp_width)}}) {
    if (std::string p = CheckPositive(name, v); !p.empty()) problems.push_back(p);
  }
  if (o.encoder.patch_size > 0 && o.encoder.image_size % o.encoder.patch_size != 0) {
    problems.push_back("--image-size: must be a multiple of --patch");
  }
  if (o.encoder.heads > 0 && o.encoder.width % o.encoder.heads != 0)
    problems.push_back("--width: must be a multiple of --heads");
  if (!(o.mae.mask_ratio > 0 && o.mae.mask_ratio < 1)) problems.push_back("--mask-ratio: must be in (0, 1)");
  return absl::StrJoin(problems, "; ");
}

}  // namespace

absl::StatusOr<TrainSummary> TrainEncoder(const EncoderTrainOptions& o) {
  if (std::string p = CheckOptions(o); !p.empty()) return absl::InvalidArgumentError(p);
  auto data = DatasetFrames::Open(o.data_dir);
  if (!data.ok()) return data.status();
  std::filesystem::create_directories(o.out_dir);
  const io::ModelConfig config = EncoderRunConfig(o, data->info());
  const std::string config_text =
      absl::StrCat(io::ModelConfigToJson(config),
                   absl::StrFormat(" mae %d %d %d %d %.4f batch %d lr %g wd %g warmup %d "
                                   "steps %d seed %d bf16 %d data %s",
                                   o.mae.decoder_width, o.mae.decoder_depth, o.mae.decoder_heads,
                                   o.mae.decoder_mlp, o.mae.mask_ratio, o.batch, o.lr, o.weight_decay,
                                   o.warmup, o.steps, o.seed, o.bf16, o.data_dir));
  SeedStep(o.seed, -1);
  ParamStore store;
  InitEncoder(config.encoder, &store);
  InitMaeDecoder(config.encoder, o.mae, &store);
  AdamW optimizer(store, {"encoder.", "mae."}, {.weight_decay = o.weight_decay});
  const std::string checkpoint = o.out_dir + "/checkpoint.safetensors";
  int64_t step = 0;
  if (auto s = MaybeResume(checkpoint, config_text, &store, &optimizer, &step); !s.ok()) return s;

  Progress progress("encoder", o.steps, step, o.out_dir + "/train.log");
  progress.Note(absl::StrFormat(
      "encoder (MAE) on %s: %d frames, encoder %d params, decoder %d params, from step %d", o.data_dir,
      data->num_frames(), store.NumElements("encoder."), store.NumElements("mae."), step));
  const int64_t N = data->num_frames(), P = config.num_patches();
  std::vector<const uint8_t*> ptrs(o.batch);
  const int64_t end = o.stop_after > 0 ? std::min(o.steps, step + o.stop_after) : o.steps;
  LossTrack track(step, end);
  while (step < end) {
    std::mt19937_64 rng(SeedStep(o.seed, step));
    for (int i = 0; i < o.batch; ++i)
      ptrs[i] = data->frame(static_cast<int64_t>(rng() % static_cast<uint64_t>(N)));
    torch::Tensor images = FramesToTensor(ptrs.data(), o.batch, data->image_size(), config.encoder);
    torch::Tensor loss;
    {
      Bf16Autocast autocast(o.bf16);
      loss = MaeLoss(store, config.encoder, o.mae, images);
    }
    optimizer.ZeroGrad();
    loss.backward();
    optimizer.Step(WarmupCosine(step, o.steps, o.warmup, o.lr));
    ++step;
    const double value = loss.item<double>();
    if (!std::isfinite(value)) {
      return absl::InternalError(absl::StrCat("encoder: loss is not finite at step ", step, " (lower --lr)"));
    }
    progress.Update(step, value, o.batch * P);
    track.Add(step, value);
    if (step % o.checkpoint_every == 0 || step == end) {
      if (auto s = SaveCheckpoint(checkpoint, store, optimizer, step, {{"config", config_text}}); !s.ok())
        return s;
    }
  }
  TrainSummary summary;
  track.Fill(&summary);
  summary.seconds = progress.Elapsed();
  if (step < o.steps) return summary;  // stopped early: checkpointed, nothing exported
  std::vector<std::pair<std::string, torch::Tensor>> encoder;
  for (size_t i = 0; i < store.names().size(); ++i) {
    if (store.names()[i].rfind("encoder.", 0) == 0)
      encoder.emplace_back(store.names()[i], store.tensors()[i]);
  }
  if (auto s = WriteTensors(o.out_dir + "/encoder.safetensors", encoder); !s.ok()) return s;
  if (auto s = WriteTextFile(o.out_dir + "/encoder.json", io::ModelConfigToJson(config)); !s.ok()) return s;
  progress.Note(
      absl::StrFormat("encoder: done, %d steps in %s", o.steps, FormatDuration(progress.Elapsed())));
  return summary;
}

}  // namespace sparseplan::train
