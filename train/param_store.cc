#include "train/param_store.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/io/safetensors.h"

namespace sparseplan::train {

const torch::Tensor& ParamStore::Add(const std::string& name, torch::Tensor value) {
  if (Has(name)) {
    std::fprintf(stderr, "ParamStore: duplicate parameter %s\n", name.c_str());
    std::abort();
  }
  index_[name] = tensors_.size();
  names_.push_back(name);
  tensors_.push_back(value.to(torch::kFloat32).contiguous().detach().set_requires_grad(true));
  return tensors_.back();
}

const torch::Tensor& ParamStore::at(const std::string& name) const {
  auto it = index_.find(name);
  if (it == index_.end()) {
    std::fprintf(stderr, "ParamStore: no parameter %s\n", name.c_str());
    std::abort();
  }
  return tensors_[it->second];
}

std::vector<torch::Tensor> ParamStore::WithPrefix(const std::string& prefix) const {
  std::vector<torch::Tensor> out;
  for (size_t i = 0; i < names_.size(); ++i) {
    if (names_[i].rfind(prefix, 0) == 0) out.push_back(tensors_[i]);
  }
  return out;
}

int64_t ParamStore::NumElements(const std::string& prefix) const {
  int64_t n = 0;
  for (const auto& t : WithPrefix(prefix)) n += t.numel();
  return n;
}

void ParamStore::SetTrainable(const std::string& prefix, bool trainable) {
  for (auto& t : WithPrefix(prefix)) t.set_requires_grad(trainable);
}

absl::Status ParamStore::Assign(const std::map<std::string, torch::Tensor>& tensors,
                                const std::string& prefix, const std::string& source) {
  std::vector<std::string> problems;
  for (size_t i = 0; i < names_.size(); ++i) {
    if (names_[i].rfind(prefix, 0) != 0) continue;
    auto it = tensors.find(names_[i]);
    if (it == tensors.end()) {
      problems.push_back(absl::StrCat(names_[i], ": missing"));
    } else if (it->second.sizes() != tensors_[i].sizes()) {
      problems.push_back(absl::StrCat(names_[i], ": shape ", c10::str(it->second.sizes()), ", expected ",
                                      c10::str(tensors_[i].sizes())));
    }
  }
  if (!problems.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": ", absl::StrJoin(problems, "; ")));
  }
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < names_.size(); ++i) {
    if (names_[i].rfind(prefix, 0) == 0) tensors_[i].copy_(tensors.at(names_[i]));
  }
  return absl::OkStatus();
}

absl::Status ReadTensors(const std::string& path, std::map<std::string, torch::Tensor>* out,
                         std::map<std::string, std::string>* metadata) {
  auto file = io::SafetensorsFile::Open(path);
  if (!file.ok()) return file.status();
  for (const io::TensorView& view : (*file)->tensors()) {
    auto values = (*file)->ReadFloat(view.name);
    if (!values.ok()) continue;  // integer tensors are not parameters
    (*out)[view.name] = FromFloats(values->data(), view.shape);
  }
  if (metadata != nullptr) *metadata = (*file)->metadata();
  return absl::OkStatus();
}

absl::Status WriteTensors(const std::string& path,
                          const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                          const std::map<std::string, std::string>& metadata) {
  std::vector<torch::Tensor> hold;
  std::vector<io::TensorToWrite> entries;
  hold.reserve(tensors.size());
  for (const auto& [name, t] : tensors) {
    hold.push_back(t.detach().to(torch::kFloat32).contiguous());
    entries.push_back({name, io::DType::kF32, hold.back().sizes().vec(), hold.back().data_ptr<float>()});
  }
  return io::WriteSafetensors(path, entries, metadata);
}

std::vector<float> ToFloats(const torch::Tensor& t) {
  torch::Tensor c = t.detach().to(torch::kFloat32).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

torch::Tensor FromFloats(const float* data, std::vector<int64_t> shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  torch::Tensor t = torch::empty(shape, torch::kFloat32);
  if (n > 0) std::memcpy(t.data_ptr<float>(), data, sizeof(float) * static_cast<size_t>(n));
  return t;
}

}  // namespace sparseplan::train
