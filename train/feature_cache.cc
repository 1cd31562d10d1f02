#include "train/feature_cache.h"

#include <algorithm>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/io/safetensors.h"
#include "train/bundle_export.h"
#include "train/dataset_frames.h"
#include "train/param_store.h"
#include "train/progress.h"
#include "train/vit_model.h"

namespace sparseplan::train {

absl::Status LoadEncoderRun(const std::string& dir, io::ModelConfig* config, ParamStore* store) {
  auto text = ReadTextFile(dir + "/encoder.json");
  if (!text.ok()) return text.status();
  auto parsed = io::ParseModelConfig(*text);
  if (!parsed.ok())
    return absl::InvalidArgumentError(absl::StrCat(dir, "/encoder.json: ", parsed.status().message()));
  *config = *parsed;
  InitEncoder(config->encoder, store);
  std::map<std::string, torch::Tensor> tensors;
  if (auto s = ReadTensors(dir + "/encoder.safetensors", &tensors); !s.ok()) return s;
  return store->Assign(tensors, "encoder.", dir + "/encoder.safetensors");
}

absl::Status BuildFeatureCache(const std::vector<std::string>& dataset_dirs, const std::string& encoder_dir,
                               const std::string& out_path, int batch) {
  if (dataset_dirs.empty()) return absl::InvalidArgumentError("cache: no dataset given (--data)");
  std::vector<DatasetFrames> datasets;
  for (const std::string& dir : dataset_dirs) {
    auto data = DatasetFrames::Open(dir);
    if (!data.ok()) return data.status();
    const sim::DatasetInfo& b = data->info();
    if (!datasets.empty()) {
      const sim::DatasetInfo& a = datasets.front().info();
      if (a.env != b.env || a.variant != b.variant || a.image_size != b.image_size ||
          a.frameskip != b.frameskip || a.proprio_dim != b.proprio_dim || a.action_dim != b.action_dim) {
        return absl::InvalidArgumentError(
            absl::StrCat(dir, ": not the same env, layout, frame size, frameskip or action/proprio dims as ",
                         dataset_dirs.front(), " (datasets cached together must match)"));
      }
    }
    datasets.push_back(*std::move(data));
  }
  io::ModelConfig config;
  ParamStore store;
  if (auto s = LoadEncoderRun(encoder_dir, &config, &store); !s.ok()) return s;
  store.SetTrainable("", false);
  const sim::DatasetInfo& first = datasets.front().info();
  int64_t N = 0;
  for (const DatasetFrames& d : datasets) N += d.num_frames();
  const int64_t P = config.num_patches(), E = config.encoder.width;
  const int Pd = first.proprio_dim, A = first.action_dim;
  std::vector<uint16_t> visual(static_cast<size_t>(N * P * E));
  std::vector<float> cls(static_cast<size_t>(N * E)), proprio(static_cast<size_t>(N * Pd)),
      actions(static_cast<size_t>(N * A));
  std::vector<int64_t> lengths;
  std::vector<std::string> infos;  // each dataset's dataset.json, for the "datasets" metadata
  torch::NoGradGuard no_grad;
  int64_t batches = 0;
  for (const DatasetFrames& d : datasets) batches += (d.num_frames() + batch - 1) / batch;
  Progress progress("cache", batches, 0, "");
  std::vector<const uint8_t*> ptrs;
  int64_t offset = 0, step = 0;  // global row of the dataset's first frame; batches done
  for (const DatasetFrames& data : datasets) {
    const int64_t n_data = data.num_frames();
    for (int64_t b0 = 0; b0 < n_data; b0 += batch) {
      const int64_t n = std::min<int64_t>(batch, n_data - b0);
      ptrs.clear();
      for (int64_t i = 0; i < n; ++i) ptrs.push_back(data.frame(b0 + i));
      EncodedFrames enc = EncodeImages(store, config.encoder,
                                       FramesToTensor(ptrs.data(), n, data.image_size(), config.encoder));
      torch::Tensor half = enc.patches.to(torch::kHalf).contiguous();
      const int64_t row = offset + b0;
      std::memcpy(visual.data() + row * P * E, half.data_ptr<at::Half>(), sizeof(uint16_t) * n * P * E);
      torch::Tensor c = enc.cls.contiguous();
      std::memcpy(cls.data() + row * E, c.data_ptr<float>(), sizeof(float) * n * E);
      progress.Update(++step, 0.0, n * P);
    }
    for (int64_t i = 0; i < n_data; ++i) {
      std::memcpy(proprio.data() + (offset + i) * Pd, data.proprio(i), sizeof(float) * Pd);
      std::memcpy(actions.data() + (offset + i) * A, data.action(i), sizeof(float) * A);
    }
    lengths.insert(lengths.end(), data.lengths().begin(), data.lengths().end());
    infos.push_back(sim::DatasetInfoToJson(data.info()));
    offset += n_data;
  }
  auto encoder_json = ReadTextFile(encoder_dir + "/encoder.json");
  if (!encoder_json.ok()) return encoder_json.status();
  const int64_t num_episodes = static_cast<int64_t>(lengths.size());
  return io::WriteSafetensors(out_path,
                              {{"visual", io::DType::kF16, {N, P, E}, visual.data()},
                               {"cls", io::DType::kF32, {N, E}, cls.data()},
                               {"proprio", io::DType::kF32, {N, Pd}, proprio.data()},
                               {"actions", io::DType::kF32, {N, A}, actions.data()},
                               {"lengths", io::DType::kI64, {num_episodes}, lengths.data()}},
                              {{"format", kFeatureCacheFormat},
                               {"dataset", sim::DatasetInfoToJson(first)},
                               {"datasets", absl::StrCat("[", absl::StrJoin(infos, ","), "]")},
                               {"encoder", *encoder_json}});
}

absl::StatusOr<FeatureCache> LoadFeatureCache(const std::string& path) {
  auto file = io::SafetensorsFile::Open(path);
  if (!file.ok()) return file.status();
  const auto& meta = (*file)->metadata();
  auto fmt = meta.find("format");
  if (fmt == meta.end() || fmt->second != kFeatureCacheFormat) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not a feature cache (metadata format != ", kFeatureCacheFormat,
                     "; build one with sparseplan-train cache)"));
  }
  FeatureCache out;
  auto info = sim::DatasetInfoFromJson(meta.count("dataset") ? meta.at("dataset") : "", path + " [dataset]");
  if (!info.ok()) return info.status();
  out.dataset = *info;
  auto enc = io::ParseModelConfig(meta.count("encoder") ? meta.at("encoder") : "");
  if (!enc.ok())
    return absl::InvalidArgumentError(absl::StrCat(path, " [encoder]: ", enc.status().message()));
  out.encoder_config = *enc;
  auto read = [&](const char* name, torch::Tensor* t) -> absl::Status {
    const io::TensorView* view = (*file)->Find(name);
    if (view == nullptr) return absl::InvalidArgumentError(absl::StrCat(path, ": missing tensor ", name));
    auto values = (*file)->ReadFloat(name);
    if (!values.ok()) return values.status();
    *t = FromFloats(values->data(), view->shape);
    return absl::OkStatus();
  };
  // The patch tokens stay float16 as stored (7.6 GB for an 18000-episode PushT cache, 15 GB as float32);
  // GatherWindows converts the rows it gathers. A visual tensor of another dtype loads as float32.
  const io::TensorView* visual = (*file)->Find("visual");
  if (visual != nullptr && visual->dtype == io::DType::kF16) {
    out.visual = torch::empty(visual->shape, torch::kHalf);
    std::memcpy(out.visual.data_ptr(), visual->bytes.data(), visual->bytes.size());
  } else if (auto s = read("visual", &out.visual); !s.ok()) {
    return s;
  }
  for (auto [name, t] : {std::pair{"cls", &out.cls}, {"proprio", &out.proprio}, {"actions", &out.actions}}) {
    if (auto s = read(name, t); !s.ok()) return s;
  }
  const io::TensorView* lengths = (*file)->Find("lengths");
  if (lengths == nullptr || lengths->dtype != io::DType::kI64 || lengths->shape.size() != 1) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": missing or mistyped tensor lengths (I64, 1-d)"));
  }
  out.lengths.resize(static_cast<size_t>(lengths->shape[0]));
  std::memcpy(out.lengths.data(), lengths->bytes.data(), lengths->bytes.size());
  int64_t total = 0;
  for (int64_t l : out.lengths) total += l;
  const int64_t N = out.visual.size(0);
  if (total != N || out.cls.size(0) != N || out.proprio.size(0) != N || out.actions.size(0) != N ||
      out.visual.dim() != 3 || out.visual.size(1) != out.encoder_config.num_patches() ||
      out.visual.size(2) != out.encoder_config.encoder.width) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": inconsistent shapes (episode lengths sum to ",
                                                   total, ", visual ", c10::str(out.visual.sizes()), ")"));
  }
  return out;
}

WindowIndex MakeWindowIndex(const std::vector<int64_t>& lengths, int num_hist, int frameskip,
                            int64_t first_episode, int64_t last_episode) {
  WindowIndex index;
  index.num_hist = num_hist;
  index.frameskip = frameskip;
  int64_t row = 0;
  for (int64_t e = 0; e < static_cast<int64_t>(lengths.size()); ++e) {
    if (e >= first_episode && e < last_episode) {
      for (int64_t t = 0; t + (num_hist + 1) * frameskip <= lengths[e]; ++t) index.starts.push_back(row + t);
    }
    row += lengths[e];
  }
  return index;
}

WindowBatch GatherWindows(const FeatureCache& cache, const io::ModelConfig& c,
                          const std::vector<int64_t>& rows, int num_hist, int frameskip, bool cls) {
  const int64_t B = static_cast<int64_t>(rows.size()), Fr = num_hist + 1, fs = frameskip;
  torch::Tensor start = torch::tensor(rows, torch::kLong).view({B, 1});
  torch::Tensor frame_rows = (start + torch::arange(Fr, torch::kLong).view({1, Fr}) * fs).flatten();  // (B*F)
  torch::Tensor action_rows =
      (frame_rows.view({B * Fr, 1}) + torch::arange(fs, torch::kLong).view({1, fs})).flatten();
  WindowBatch out;
  if (cls) {
    out.visual = cache.cls.index_select(0, frame_rows).view({B, Fr, 1, -1});
  } else {
    out.visual = cache.visual.index_select(0, frame_rows)
                     .to(torch::kFloat)
                     .view({B, Fr, cache.visual.size(1), cache.visual.size(2)});
  }
  torch::Tensor pm = torch::tensor(c.proprio.mean), ps = torch::tensor(c.proprio.std);
  torch::Tensor am = torch::tensor(c.action.mean), as = torch::tensor(c.action.std);
  out.proprio = ((cache.proprio.index_select(0, frame_rows) - pm) / ps).view({B, Fr, -1});
  out.actions =
      ((cache.actions.index_select(0, action_rows) - am) / as).view({B, Fr, fs * cache.actions.size(1)});
  return out;
}

}  // namespace sparseplan::train
