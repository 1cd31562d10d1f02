#include "core/io/model_config.h"

#include <cmath>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "nlohmann/json.hpp"

namespace sparseplan::io {
namespace {

using nlohmann::json;

// Collects every problem instead of stopping at the first, so a bad model.json is fixed in one pass.
class FieldReader {
 public:
  explicit FieldReader(std::vector<std::string>* errors) : errors_(errors) {}

  const json* Object(const json& parent, const std::string& key, const std::string& path) {
    auto it = parent.find(key);
    if (it == parent.end()) {
      Error(path, "missing object");
      return nullptr;
    }
    if (!it->is_object()) {
      Error(path, "must be an object");
      return nullptr;
    }
    return &*it;
  }

  void Int(const json& obj, const std::string& key, const std::string& path, int* out, bool required,
           int min_value = 1) {
    auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) Error(path, "missing integer");
      return;
    }
    if (!it->is_number_integer()) {
      Error(path, "must be an integer");
      return;
    }
    const int64_t v = it->get<int64_t>();
    if (v < min_value || v > (1 << 24)) {
      Error(path, absl::StrCat("must be in [", min_value, ", 16777216], got ", v));
      return;
    }
    *out = static_cast<int>(v);
  }

  void Float(const json& obj, const std::string& key, const std::string& path, float* out, bool required) {
    auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) Error(path, "missing number");
      return;
    }
    if (!it->is_number() || !std::isfinite(it->get<double>())) {
      Error(path, "must be a finite number");
      return;
    }
    *out = static_cast<float>(it->get<double>());
  }

  void String(const json& obj, const std::string& key, const std::string& path, std::string* out,
              bool required) {
    auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) Error(path, "missing string");
      return;
    }
    if (!it->is_string()) {
      Error(path, "must be a string");
      return;
    }
    *out = it->get<std::string>();
  }

  void FloatArray(const json& obj, const std::string& key, const std::string& path, size_t expected,
                  std::vector<float>* out, bool required) {
    auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) Error(path, absl::StrCat("missing array of ", expected, " numbers"));
      return;
    }
    if (!it->is_array() || it->size() != expected) {
      Error(path, absl::StrCat("must be an array of ", expected, " numbers"));
      return;
    }
    out->clear();
    for (const json& v : *it) {
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        Error(path, "elements must be finite numbers");
        return;
      }
      out->push_back(static_cast<float>(v.get<double>()));
    }
  }

  void Error(const std::string& path, const std::string& what) {
    errors_->push_back(absl::StrCat(path, ": ", what));
  }

 private:
  std::vector<std::string>* errors_;
};

void ReadVectorInput(FieldReader& r, const json& obj, const std::string& name, bool with_bounds,
                     VectorInputConfig* out) {
  r.Int(obj, "dim", name + ".dim", &out->dim, true);
  r.Int(obj, "emb_dim", name + ".emb_dim", &out->emb_dim, false);
  if (out->emb_dim > 64) r.Error(name + ".emb_dim", "must be <= 64");
  if (out->dim > 1024) r.Error(name + ".dim", "must be <= 1024");
  const size_t n = static_cast<size_t>(out->dim);
  out->mean.assign(n, 0.0f);
  out->std.assign(n, 1.0f);
  r.FloatArray(obj, "mean", name + ".mean", n, &out->mean, false);
  r.FloatArray(obj, "std", name + ".std", n, &out->std, false);
  for (size_t i = 0; i < out->std.size(); ++i) {
    if (!(out->std[i] > 0.0f)) {
      r.Error(absl::StrCat(name, ".std[", i, "]"), "must be > 0");
    }
  }
  if (with_bounds) {
    out->low.assign(n, -1.0f);
    out->high.assign(n, 1.0f);
    r.FloatArray(obj, "low", name + ".low", n, &out->low, false);
    r.FloatArray(obj, "high", name + ".high", n, &out->high, false);
    for (size_t i = 0; i < out->low.size() && i < out->high.size(); ++i) {
      if (!(out->low[i] < out->high[i])) {
        r.Error(absl::StrCat(name, ".low[", i, "]"), "must be < high");
      }
    }
  }
}

}  // namespace

absl::StatusOr<VisualTokens> ParseVisualTokens(const std::string& name) {
  if (name == "patch") return VisualTokens::kPatch;
  if (name == "cls") return VisualTokens::kCls;
  return absl::InvalidArgumentError(
      absl::StrCat("predictor.visual_tokens: unknown '", name, "' (expected patch or cls)"));
}

const char* VisualTokensName(VisualTokens v) { return v == VisualTokens::kCls ? "cls" : "patch"; }

absl::StatusOr<ModelConfig> ParseModelConfig(const std::string& json_text) {
  json root = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return absl::InvalidArgumentError("model.json: not valid JSON");
  if (!root.is_object()) return absl::InvalidArgumentError("model.json: must be a JSON object");

  std::vector<std::string> errors;
  FieldReader r(&errors);
  ModelConfig c;
  std::string format;
  r.String(root, "format", "format", &format, true);
  if (!format.empty() && format != "sparseplan.bundle/1") {
    r.Error("format", absl::StrCat("unsupported '", format, "' (expected 'sparseplan.bundle/1')"));
  }
  r.String(root, "name", "name", &c.name, false);
  r.String(root, "weights", "weights", &c.weights_file, false);
  if (c.weights_file.find('/') != std::string::npos || c.weights_file.find("..") != std::string::npos) {
    r.Error("weights", "must be a file name inside the bundle folder");
  }

  if (const json* e = r.Object(root, "encoder", "encoder")) {
    EncoderConfig& ec = c.encoder;
    std::string variant = "dino_v1";
    r.String(*e, "variant", "encoder.variant", &variant, false);
    if (variant == "dino_v1") {
      ec.variant = EncoderVariant::kDinoV1;
    } else if (variant == "dinov2") {
      ec.variant = EncoderVariant::kDinoV2;
    } else {
      r.Error("encoder.variant", absl::StrCat("unknown '", variant, "' (expected dino_v1 or dinov2)"));
    }
    r.Int(*e, "image_size", "encoder.image_size", &ec.image_size, true);
    const size_t errors_before_patch = errors.size();
    r.Int(*e, "patch_size", "encoder.patch_size", &ec.patch_size, true);
    const bool patch_ok = errors.size() == errors_before_patch;
    r.Int(*e, "width", "encoder.width", &ec.width, true);
    r.Int(*e, "depth", "encoder.depth", &ec.depth, true);
    const size_t errors_before_heads = errors.size();
    r.Int(*e, "heads", "encoder.heads", &ec.heads, true);
    const bool heads_ok = errors.size() == errors_before_heads;
    r.Int(*e, "mlp_width", "encoder.mlp_width", &ec.mlp_width, true);
    r.Float(*e, "layer_norm_eps", "encoder.layer_norm_eps", &ec.layer_norm_eps, false);
    ec.pos_embed_grid = ec.patch_size > 0 ? ec.image_size / ec.patch_size : 0;
    r.Int(*e, "pos_embed_grid", "encoder.pos_embed_grid", &ec.pos_embed_grid, false);
    r.Float(*e, "interpolate_offset", "encoder.interpolate_offset", &ec.interpolate_offset, false);
    std::vector<float> mean(ec.pixel_mean, ec.pixel_mean + 3), stdv(ec.pixel_std, ec.pixel_std + 3);
    r.FloatArray(*e, "pixel_mean", "encoder.pixel_mean", 3, &mean, false);
    r.FloatArray(*e, "pixel_std", "encoder.pixel_std", 3, &stdv, false);
    for (int i = 0; i < 3 && i < static_cast<int>(mean.size()) && i < static_cast<int>(stdv.size()); ++i) {
      ec.pixel_mean[i] = mean[i];
      ec.pixel_std[i] = stdv[i];
      if (!(stdv[i] > 0)) r.Error(absl::StrCat("encoder.pixel_std[", i, "]"), "must be > 0");
    }
    if (patch_ok && ec.patch_size > 0 && ec.image_size % ec.patch_size != 0) {
      r.Error("encoder.image_size", absl::StrCat("must be a multiple of patch_size (", ec.patch_size, ")"));
    }
    if (heads_ok && ec.heads > 0 && ec.width % ec.heads != 0) {
      r.Error("encoder.width", absl::StrCat("must be a multiple of heads (", ec.heads, ")"));
    }
    if (!(ec.layer_norm_eps > 0)) r.Error("encoder.layer_norm_eps", "must be > 0");
    if (ec.interpolate_offset < 0) r.Error("encoder.interpolate_offset", "must be >= 0");
  }

  if (const json* p = r.Object(root, "predictor", "predictor")) {
    PredictorConfig& pc = c.predictor;
    r.Int(*p, "depth", "predictor.depth", &pc.depth, true);
    r.Int(*p, "heads", "predictor.heads", &pc.heads, true);
    r.Int(*p, "dim_head", "predictor.dim_head", &pc.dim_head, true);
    r.Int(*p, "mlp_width", "predictor.mlp_width", &pc.mlp_width, true);
    r.Int(*p, "num_hist", "predictor.num_hist", &pc.num_hist, true);
    r.Float(*p, "layer_norm_eps", "predictor.layer_norm_eps", &pc.layer_norm_eps, false);
    if (!(pc.layer_norm_eps > 0)) r.Error("predictor.layer_norm_eps", "must be > 0");
    std::string pe = "spatiotemporal";
    r.String(*p, "pos_embedding", "predictor.pos_embedding", &pe, false);
    if (pe == "spatiotemporal") {
      pc.pos_embedding = PosEmbedding::kSpatioTemporal;
    } else if (pe == "frame") {
      pc.pos_embedding = PosEmbedding::kFrame;
    } else {
      r.Error("predictor.pos_embedding",
              absl::StrCat("unknown '", pe, "' (expected spatiotemporal or frame)"));
    }
    std::string vt = "patch";
    r.String(*p, "visual_tokens", "predictor.visual_tokens", &vt, false);
    if (auto parsed = ParseVisualTokens(vt); parsed.ok()) {
      pc.visual_tokens = *parsed;
    } else {
      r.Error("predictor.visual_tokens", absl::StrCat("unknown '", vt, "' (expected patch or cls)"));
    }
  }

  if (const json* a = r.Object(root, "action", "action")) {
    ReadVectorInput(r, *a, "action", /*with_bounds=*/true, &c.action);
    r.Int(*a, "frameskip", "action.frameskip", &c.frameskip, true);
  }
  if (const json* p = r.Object(root, "proprio", "proprio")) {
    ReadVectorInput(r, *p, "proprio", /*with_bounds=*/false, &c.proprio);
  }
  if (auto it = root.find("objective"); it != root.end()) {
    if (!it->is_object()) {
      r.Error("objective", "must be an object");
    } else {
      r.Float(*it, "alpha", "objective.alpha", &c.alpha, false);
      if (c.alpha < 0) r.Error("objective.alpha", "must be >= 0");
    }
  }

  if (!errors.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("model.json: ", absl::StrJoin(errors, "; ")));
  }
  return c;
}

std::string ModelConfigToJson(const ModelConfig& c) {
  const EncoderConfig& e = c.encoder;
  const PredictorConfig& p = c.predictor;
  json root = {
      {"format", "sparseplan.bundle/1"},
      {"name", c.name},
      {"weights", c.weights_file},
      {"encoder",
       {{"variant", e.variant == EncoderVariant::kDinoV2 ? "dinov2" : "dino_v1"},
        {"image_size", e.image_size},
        {"patch_size", e.patch_size},
        {"width", e.width},
        {"depth", e.depth},
        {"heads", e.heads},
        {"mlp_width", e.mlp_width},
        {"layer_norm_eps", e.layer_norm_eps},
        {"pos_embed_grid", e.pos_embed_grid},
        {"interpolate_offset", e.interpolate_offset},
        {"pixel_mean", std::vector<float>(e.pixel_mean, e.pixel_mean + 3)},
        {"pixel_std", std::vector<float>(e.pixel_std, e.pixel_std + 3)}}},
      {"predictor",
       {{"depth", p.depth},
        {"heads", p.heads},
        {"dim_head", p.dim_head},
        {"mlp_width", p.mlp_width},
        {"layer_norm_eps", p.layer_norm_eps},
        {"pos_embedding", p.pos_embedding == PosEmbedding::kFrame ? "frame" : "spatiotemporal"},
        {"num_hist", p.num_hist},
        {"visual_tokens", VisualTokensName(p.visual_tokens)}}},
      {"action",
       {{"dim", c.action.dim},
        {"frameskip", c.frameskip},
        {"emb_dim", c.action.emb_dim},
        {"mean", c.action.mean},
        {"std", c.action.std},
        {"low", c.action.low},
        {"high", c.action.high}}},
      {"proprio",
       {{"dim", c.proprio.dim},
        {"emb_dim", c.proprio.emb_dim},
        {"mean", c.proprio.mean},
        {"std", c.proprio.std}}},
      {"objective", {{"alpha", c.alpha}}},
  };
  return root.dump(2) + "\n";
}

}  // namespace sparseplan::io
