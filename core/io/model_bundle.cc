#include "core/io/model_bundle.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <set>
#include <sstream>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/io/safetensors.h"

namespace sparseplan::io {
namespace {

// One tensor of the checkpoint contract bound to the buffer that holds it.
struct TensorSlot {
  std::string name;
  std::vector<int64_t> shape;
  std::vector<float>* buffer;
};

int64_t NumElements(const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::string ShapeString(const std::vector<int64_t>& shape) {
  return absl::StrCat("[", absl::StrJoin(shape, ", "), "]");
}

// Enumerates every tensor of `config` in checkpoint order, bound to `w` (sizes LinearWeights' dims).
// The single source of truth for names and shapes: loading, writing and random init all use it.
std::vector<TensorSlot> BindSlots(const ModelConfig& c, ModelWeights* w) {
  std::vector<TensorSlot> slots;
  auto add = [&](std::string name, std::vector<int64_t> shape, std::vector<float>* buf) {
    slots.push_back({std::move(name), std::move(shape), buf});
  };
  auto linear = [&](const std::string& prefix, LinearWeights* l, int out, int in, bool bias,
                    std::vector<int64_t> weight_shape = {}) {
    l->out = out;
    l->in = in;
    add(prefix + ".weight", weight_shape.empty() ? std::vector<int64_t>{out, in} : weight_shape, &l->w);
    if (bias) add(prefix + ".bias", {out}, &l->b);
  };
  auto norm = [&](const std::string& prefix, NormWeights* n, int width) {
    add(prefix + ".weight", {width}, &n->gamma);
    add(prefix + ".bias", {width}, &n->beta);
  };

  const EncoderConfig& e = c.encoder;
  const int E = e.width, p = e.patch_size, g = e.pos_embed_grid;
  EncoderWeights& ew = w->encoder;
  add("encoder.cls_token", {1, 1, E}, &ew.cls_token);
  add("encoder.pos_embed", {1, 1 + static_cast<int64_t>(g) * g, E}, &ew.pos_embed);
  linear("encoder.patch_embed.proj", &ew.patch_embed, E, 3 * p * p, true, {E, 3, p, p});
  ew.blocks.resize(e.depth);
  for (int i = 0; i < e.depth; ++i) {
    const std::string b = absl::StrCat("encoder.blocks.", i);
    EncoderBlockWeights& bw = ew.blocks[i];
    norm(b + ".norm1", &bw.norm1, E);
    linear(b + ".attn.qkv", &bw.qkv, 3 * E, E, true);
    linear(b + ".attn.proj", &bw.proj, E, E, true);
    if (e.variant == EncoderVariant::kDinoV2) {
      add(b + ".ls1.gamma", {E}, &bw.ls1);
      add(b + ".ls2.gamma", {E}, &bw.ls2);
    } else {
      bw.ls1.assign(E, 1.0f);
      bw.ls2.assign(E, 1.0f);
    }
    norm(b + ".norm2", &bw.norm2, E);
    linear(b + ".mlp.fc1", &bw.fc1, e.mlp_width, E, true);
    linear(b + ".mlp.fc2", &bw.fc2, E, e.mlp_width, true);
  }
  norm("encoder.norm", &ew.norm, E);

  const PredictorConfig& pc = c.predictor;
  const int D = c.token_width();
  PredictorWeights& pw = w->predictor;
  // num_hist * T rows (spatiotemporal; T = P patch tokens or 1 CLS token) or num_hist rows (frame).
  add("predictor.pos_embedding", {1, c.pos_embedding_rows(), D}, &pw.pos_embedding);
  pw.layers.resize(pc.depth);
  for (int i = 0; i < pc.depth; ++i) {
    const std::string l = absl::StrCat("predictor.transformer.layers.", i);
    PredictorLayerWeights& lw = pw.layers[i];
    norm(l + ".0.norm", &lw.attn_norm, D);
    linear(l + ".0.to_qkv", &lw.to_qkv, 3 * pc.inner(), D, false);
    linear(l + ".0.to_out.0", &lw.to_out, D, pc.inner(), true);
    norm(l + ".1.net.0", &lw.mlp_norm, D);
    linear(l + ".1.net.1", &lw.fc1, pc.mlp_width, D, true);
    linear(l + ".1.net.4", &lw.fc2, D, pc.mlp_width, true);
  }
  norm("predictor.transformer.norm", &pw.norm, D);

  const int fsA = c.step_action_dim();
  linear("action_encoder.patch_embed", &w->action_encoder, c.action.emb_dim, fsA, true,
         {c.action.emb_dim, fsA, 1});
  linear("proprio_encoder.patch_embed", &w->proprio_encoder, c.proprio.emb_dim, c.proprio.dim, true,
         {c.proprio.emb_dim, c.proprio.dim, 1});
  return slots;
}

// Why predictor.pos_embedding has the wrong row count, in terms of the config fields that set it.
std::string PosEmbeddingHint(const ModelConfig& c, const std::vector<int64_t>& stored) {
  const PredictorConfig& pc = c.predictor;
  const bool spatial = pc.pos_embedding == PosEmbedding::kSpatioTemporal;
  std::string hint =
      absl::StrCat(" (predictor.visual_tokens '", VisualTokensName(pc.visual_tokens),
                   "' with predictor.pos_embedding '", spatial ? "spatiotemporal" : "frame", "': ");
  if (spatial) {
    absl::StrAppend(&hint, "num_hist ", pc.num_hist, " x ", c.predictor_tokens(),
                    c.cls_tokens() ? " CLS token" : " patches", " = ", c.pos_embedding_rows(), " rows");
  } else {
    absl::StrAppend(&hint, "num_hist = ", pc.num_hist, " rows");
  }
  if (stored.size() == 3 && stored[2] == c.token_width() && spatial) {
    const int64_t rows = stored[1], P = c.num_patches();
    if (c.cls_tokens() && rows == static_cast<int64_t>(pc.num_hist) * P) {
      absl::StrAppend(&hint, "; the stored rows fit patch tokens: is this a patch-token model (\"patch\")?");
    } else if (!c.cls_tokens() && rows == pc.num_hist && P != 1) {
      absl::StrAppend(&hint,
                      "; the stored rows fit one token per frame: is this a CLS-token model (\"cls\")?");
    }
  }
  return hint + ")";
}

bool IsIgnorable(const std::string& name) {
  return name == "encoder.mask_token" || name.rfind("encoder.head.", 0) == 0 || name == "encoder.head";
}

absl::StatusOr<std::string> ReadTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open"));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

std::vector<ExpectedTensor> ExpectedTensors(const ModelConfig& config) {
  ModelWeights scratch;
  std::vector<ExpectedTensor> out;
  for (const TensorSlot& s : BindSlots(config, &scratch)) out.push_back({s.name, s.shape});
  return out;
}

absl::StatusOr<std::unique_ptr<ModelBundle>> LoadModelBundleFiles(const ModelConfig& config,
                                                                  const std::string& weights_path) {
  auto file = SafetensorsFile::Open(weights_path);
  if (!file.ok()) return file.status();
  auto bundle = std::make_unique<ModelBundle>();
  bundle->config = config;
  std::vector<std::string> errors;
  std::set<std::string> used;
  for (const TensorSlot& slot : BindSlots(config, &bundle->weights)) {
    const TensorView* view = (*file)->Find(slot.name);
    if (view == nullptr) {
      errors.push_back(absl::StrCat(slot.name, ": missing (expected shape ", ShapeString(slot.shape), ")"));
      continue;
    }
    used.insert(slot.name);
    if (view->shape != slot.shape) {
      errors.push_back(absl::StrCat(
          slot.name, ": shape ", ShapeString(view->shape), " but the config needs ", ShapeString(slot.shape),
          slot.name == "predictor.pos_embedding" ? PosEmbeddingHint(config, view->shape) : std::string()));
      continue;
    }
    if (view->dtype != DType::kF32 && view->dtype != DType::kF16 && view->dtype != DType::kBF16) {
      errors.push_back(
          absl::StrCat(slot.name, ": dtype ", DTypeName(view->dtype), " (expected F32, F16 or BF16)"));
      continue;
    }
    slot.buffer->resize(static_cast<size_t>(NumElements(slot.shape)));
    ConvertToFloat(*view, slot.buffer->data());
    for (float v : *slot.buffer) {
      if (!std::isfinite(v)) {
        errors.push_back(absl::StrCat(slot.name, ": contains NaN or Inf"));
        break;
      }
    }
  }
  for (const TensorView& t : (*file)->tensors()) {
    if (!used.count(t.name) && !IsIgnorable(t.name)) {
      errors.push_back(absl::StrCat(t.name, ": unexpected tensor for this config"));
    }
  }
  if (!errors.empty()) {
    constexpr size_t kMaxListed = 20;
    const size_t total = errors.size();
    std::string more;
    if (errors.size() > kMaxListed) {
      more = absl::StrCat("; and ", errors.size() - kMaxListed, " more");
      errors.resize(kMaxListed);
    }
    return absl::InvalidArgumentError(
        absl::StrCat(weights_path, ": ", total, " problem(s): ", absl::StrJoin(errors, "; "), more));
  }
  return bundle;
}

absl::StatusOr<std::unique_ptr<ModelBundle>> LoadModelBundle(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return absl::NotFoundError(absl::StrCat(dir, ": not a model bundle folder"));
  }
  auto text = ReadTextFile(dir + "/model.json");
  if (!text.ok()) return text.status();
  auto config = ParseModelConfig(*text);
  if (!config.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(dir, "/", config.status().message()));
  }
  const std::string weights_path = dir + "/" + config->weights_file;
  if (!std::filesystem::exists(weights_path, ec)) {
    return absl::NotFoundError(absl::StrCat(weights_path, ": weights file missing"));
  }
  auto bundle = LoadModelBundleFiles(*config, weights_path);
  if (!bundle.ok()) return bundle.status();
  (*bundle)->path = dir;
  return bundle;
}

absl::Status WriteModelBundle(const ModelBundle& bundle, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(dir, ": cannot create: ", ec.message()));
  ModelWeights copy = bundle.weights;  // BindSlots needs mutable pointers; writing reads only
  std::vector<TensorToWrite> tensors;
  for (const TensorSlot& s : BindSlots(bundle.config, &copy)) {
    if (static_cast<int64_t>(s.buffer->size()) != NumElements(s.shape)) {
      return absl::InvalidArgumentError(absl::StrCat(s.name, ": holds ", s.buffer->size(), " values, shape ",
                                                     ShapeString(s.shape), " needs ", NumElements(s.shape)));
    }
    tensors.push_back({s.name, DType::kF32, s.shape, s.buffer->data()});
  }
  if (absl::Status st = WriteSafetensors(dir + "/" + bundle.config.weights_file, tensors); !st.ok())
    return st;
  std::ofstream out(dir + "/model.json");
  out << ModelConfigToJson(bundle.config);
  out.close();
  if (!out) return absl::InternalError(absl::StrCat(dir, "/model.json: write failed"));
  return absl::OkStatus();
}

std::unique_ptr<ModelBundle> MakeRandomModelBundle(const ModelConfig& config, uint64_t seed) {
  auto bundle = std::make_unique<ModelBundle>();
  bundle->config = config;
  std::mt19937_64 gen(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (const TensorSlot& s : BindSlots(config, &bundle->weights)) {
    const size_t n = static_cast<size_t>(NumElements(s.shape));
    s.buffer->resize(n);
    const std::string& name = s.name;
    const bool is_norm_weight = name.find("norm") != std::string::npos && name.ends_with(".weight");
    const bool is_mlp_norm = name.find(".1.net.0.") != std::string::npos;
    float base = 0.0f, scale = 0.02f;
    if (is_norm_weight || (is_mlp_norm && name.ends_with(".weight"))) {
      base = 1.0f, scale = 0.1f;
    } else if (name.ends_with(".gamma")) {
      base = 0.5f, scale = 0.1f;
    } else if (name.ends_with(".bias")) {
      scale = 0.05f;
    } else if (name.ends_with(".weight") && s.shape.size() >= 2) {
      int64_t fan_in = 1;
      for (size_t i = 1; i < s.shape.size(); ++i) fan_in *= s.shape[i];
      scale = 1.0f / std::sqrt(static_cast<float>(fan_in));
    } else {
      scale = 0.1f;  // cls token, positional embeddings
    }
    for (size_t i = 0; i < n; ++i) (*s.buffer)[i] = base + scale * normal(gen);
  }
  return bundle;
}

}  // namespace sparseplan::io
