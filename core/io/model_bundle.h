// ModelBundle: a world model's config plus its weights, loaded from a bundle folder
// (model.json + safetensors, docs/BUNDLE.md) and validated as a whole.
//
// Weights are plain row-major float32 buffers in PyTorch's layout (Linear weight = (out, in)).
// Immutable after load; shared read-only by every thread and session.
#ifndef SPARSEPLAN_CORE_IO_MODEL_BUNDLE_H_
#define SPARSEPLAN_CORE_IO_MODEL_BUNDLE_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/io/model_config.h"

namespace sparseplan::io {

struct LinearWeights {
  int out = 0, in = 0;
  std::vector<float> w;  // (out, in)
  std::vector<float> b;  // (out), empty when the layer has no bias
};

struct NormWeights {
  std::vector<float> gamma, beta;  // (width)
};

struct EncoderBlockWeights {
  NormWeights norm1, norm2;
  LinearWeights qkv;            // (3E, E), with bias
  LinearWeights proj;           // (E, E)
  LinearWeights fc1;            // (mlp, E)
  LinearWeights fc2;            // (E, mlp)
  std::vector<float> ls1, ls2;  // (E) LayerScale; all ones for dino_v1
};

struct EncoderWeights {
  LinearWeights patch_embed;     // (E, 3*p*p): conv weight flattened over (c, ky, kx)
  std::vector<float> cls_token;  // (E)
  std::vector<float> pos_embed;  // (1 + g*g, E) as stored; the encoder interpolates it to G x G
  std::vector<EncoderBlockWeights> blocks;
  NormWeights norm;
};

struct PredictorLayerWeights {
  NormWeights attn_norm;
  LinearWeights to_qkv;  // (3*inner, D), no bias
  LinearWeights to_out;  // (D, inner)
  NormWeights mlp_norm;
  LinearWeights fc1;  // (mlp, D)
  LinearWeights fc2;  // (D, mlp)
};

struct PredictorWeights {
  std::vector<float> pos_embedding;  // (num_hist*P, D) or (num_hist, D)
  std::vector<PredictorLayerWeights> layers;
  NormWeights norm;
};

struct ModelWeights {
  EncoderWeights encoder;
  PredictorWeights predictor;
  LinearWeights action_encoder;   // (emb, fs*A)
  LinearWeights proprio_encoder;  // (emb, proprio dim)
};

struct ModelBundle {
  ModelConfig config;
  ModelWeights weights;
  std::string path;  // the folder it was loaded from ("" when built in memory)
};

// Loads `dir`/model.json and its weights file. Checks every expected tensor's presence, shape and
// finiteness, rejects unexpected tensors (except the ignorable ones in docs/BUNDLE.md) and reports
// all problems in one InvalidArgument error; NotFound when the folder or a file is missing.
absl::StatusOr<std::unique_ptr<ModelBundle>> LoadModelBundle(const std::string& dir);

// As LoadModelBundle, from a config already parsed and a safetensors file path.
absl::StatusOr<std::unique_ptr<ModelBundle>> LoadModelBundleFiles(const ModelConfig& config,
                                                                  const std::string& weights_path);

// The expected tensor names and PyTorch shapes for a config (the checkpoint contract).
struct ExpectedTensor {
  std::string name;
  std::vector<int64_t> shape;
};
std::vector<ExpectedTensor> ExpectedTensors(const ModelConfig& config);

// Writes `bundle` to `dir` (created if absent) as model.json + F32 safetensors, with the tensors
// in their checkpoint names and shapes. Used by tests, benchmarks and the trainer's export.
absl::Status WriteModelBundle(const ModelBundle& bundle, const std::string& dir);

// Fills a bundle with seeded random weights of the config's shapes (for demos, tests, benchmarks).
std::unique_ptr<ModelBundle> MakeRandomModelBundle(const ModelConfig& config, uint64_t seed);

}  // namespace sparseplan::io

#endif  // SPARSEPLAN_CORE_IO_MODEL_BUNDLE_H_
