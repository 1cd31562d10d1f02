// ParamStore: named float32 tensors, the trainer's parameters. Names are the engine bundle's checkpoint
// names (docs/BUNDLE.md: "encoder.blocks.0.attn.qkv.weight",
// "predictor.transformer.layers.0.0.to_qkv.weight",
// ...), so export is a copy and the model code reads like the layout it implements.
#ifndef SPARSEPLAN_TRAIN_PARAM_STORE_H_
#define SPARSEPLAN_TRAIN_PARAM_STORE_H_

#include <torch/torch.h>

#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace sparseplan::train {

class ParamStore {
 public:
  // Adds `value` (converted to float32, contiguous) under `name`, trainable unless frozen later.
  // REQUIRES: `name` is not present.
  const torch::Tensor& Add(const std::string& name, torch::Tensor value);
  bool Has(const std::string& name) const { return index_.count(name) != 0; }
  // REQUIRES: Has(name) (aborts with the name otherwise: a missing name is a programming error).
  const torch::Tensor& at(const std::string& name) const;

  // Names in insertion order, and the tensors in the same order.
  const std::vector<std::string>& names() const { return names_; }
  const std::vector<torch::Tensor>& tensors() const { return tensors_; }
  // Tensors whose names start with `prefix`.
  std::vector<torch::Tensor> WithPrefix(const std::string& prefix) const;
  int64_t NumElements(const std::string& prefix = "") const;
  // Turns gradients on or off for every tensor whose name starts with `prefix`.
  void SetTrainable(const std::string& prefix, bool trainable);

  // Copies values from `tensors` (name -> tensor) into the same-named parameters. Every parameter with
  // `prefix` must be present with its shape; all mismatches are reported in one InvalidArgument.
  absl::Status Assign(const std::map<std::string, torch::Tensor>& tensors, const std::string& prefix,
                      const std::string& source);

 private:
  std::vector<std::string> names_;
  std::vector<torch::Tensor> tensors_;
  std::map<std::string, size_t> index_;
};

// Reads every float tensor of a safetensors file (converted to float32). Errors name the file.
absl::Status ReadTensors(const std::string& path, std::map<std::string, torch::Tensor>* out,
                         std::map<std::string, std::string>* metadata = nullptr);
// Writes name -> tensor pairs (in the given order) as F32 safetensors, atomically.
absl::Status WriteTensors(const std::string& path,
                          const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                          const std::map<std::string, std::string>& metadata = {});

// Host copies as float vectors (contiguous float32).
std::vector<float> ToFloats(const torch::Tensor& t);
torch::Tensor FromFloats(const float* data, std::vector<int64_t> shape);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_PARAM_STORE_H_
