#include "train/training_common.h"

#include <ATen/autocast_mode.h>
#include <dlfcn.h>

#include <algorithm>
#include <filesystem>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "sim/random.h"

namespace sparseplan::train {

void SetComputeThreads(int threads) {
  torch::set_num_threads(threads);
  // Looked up at run time: libtorch reaches BLAS through Debian's libblas.so.3 alternative, which may or may
  // not be OpenBLAS, so the symbol is absent from some installs.
  using SetBlasThreads = void (*)(int);
  if (auto set_blas = reinterpret_cast<SetBlasThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads")))
    set_blas(threads);
}

uint64_t SeedStep(uint64_t seed, int64_t step) {
  const uint64_t s = sim::MixSeed(seed, static_cast<uint64_t>(step));
  torch::manual_seed(s & 0x7fffffffffffffffull);
  return s;
}

Bf16Autocast::Bf16Autocast(bool enabled) : enabled_(enabled) {
  if (!enabled_) return;
  at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
  at::autocast::set_cpu_enabled(true);
}

Bf16Autocast::~Bf16Autocast() {
  if (!enabled_) return;
  at::autocast::set_cpu_enabled(false);
  at::autocast::clear_cache();
}

namespace {
constexpr char kParamPrefix[] = "param/";
}  // namespace

absl::Status SaveCheckpoint(const std::string& path, const ParamStore& store, const AdamW& optimizer,
                            int64_t step, const std::map<std::string, std::string>& extra) {
  std::vector<std::pair<std::string, torch::Tensor>> tensors;
  for (size_t i = 0; i < store.names().size(); ++i)
    tensors.emplace_back(kParamPrefix + store.names()[i], store.tensors()[i]);
  optimizer.AppendState(&tensors);
  std::map<std::string, std::string> meta = extra;
  meta["step"] = absl::StrCat(step);
  meta["format"] = "sparseplan.checkpoint/1";
  return WriteTensors(path, tensors, meta);
}

std::map<std::string, torch::Tensor> CheckpointParams(const std::map<std::string, torch::Tensor>& tensors) {
  std::map<std::string, torch::Tensor> params;
  const size_t n = sizeof(kParamPrefix) - 1;
  for (const auto& [name, t] : tensors) {
    if (name.compare(0, n, kParamPrefix) == 0) params[name.substr(n)] = t;
  }
  return params;
}

absl::Status MaybeResume(const std::string& path, const std::string& config_text, ParamStore* store,
                         AdamW* optimizer, int64_t* step) {
  *step = 0;
  if (!std::filesystem::exists(path)) return absl::OkStatus();
  std::map<std::string, torch::Tensor> tensors;
  std::map<std::string, std::string> meta;
  if (auto s = ReadTensors(path, &tensors, &meta); !s.ok()) return s;
  if (meta["config"] != config_text) {
    return absl::FailedPreconditionError(absl::StrCat(
        path,
        ": the checkpoint was made with other settings; use another --out folder or delete the checkpoint"));
  }
  int64_t saved = 0;
  if (!absl::SimpleAtoi(meta["step"], &saved))
    return absl::InvalidArgumentError(absl::StrCat(path, ": bad step"));
  if (auto s = store->Assign(CheckpointParams(tensors), "", path); !s.ok()) return s;
  if (auto s = optimizer->LoadState(tensors, saved); !s.ok()) return s;
  *step = saved;
  return absl::OkStatus();
}

void LossTrack::Add(int64_t, double loss) { losses_.push_back(loss); }

void LossTrack::Fill(TrainSummary* summary) const {
  summary->start_step = start_;
  summary->end_step = start_ + static_cast<int64_t>(losses_.size());
  if (losses_.empty()) return;
  const size_t tenth = std::max<size_t>(1, losses_.size() / 10);
  double a = 0, b = 0;
  for (size_t i = 0; i < tenth; ++i) {
    a += losses_[i];
    b += losses_[losses_.size() - 1 - i];
  }
  summary->first_loss = a / static_cast<double>(tenth);
  summary->last_loss = b / static_cast<double>(tenth);
}

std::string CheckPositive(const char* name, double value) {
  return value > 0 ? "" : absl::StrCat(name, ": must be > 0");
}

}  // namespace sparseplan::train
