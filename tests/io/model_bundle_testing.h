// Shared by the model bundle tests: a fixture holding a written random bundle of the small preset whose
// weights file a test can edit tensor by tensor, and bit-for-bit comparison of two bundles' weights.
#ifndef SPARSEPLAN_TESTS_IO_MODEL_BUNDLE_TESTING_H_
#define SPARSEPLAN_TESTS_IO_MODEL_BUNDLE_TESTING_H_

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_bundle.h"
#include "core/io/safetensors.h"
#include "gtest/gtest.h"

namespace sparseplan::io {

// Debian's abseil has its own string_view, which gmock's string matchers do not accept.
std::string Message(const absl::Status& s);

// A tensor read back from a file, to be modified and rewritten.
struct Tensor {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;

  float* floats() { return reinterpret_cast<float*>(bytes.data()); }
};

// Each test gets its own folder under the test temp dir with the random SmallConfig bundle of seed 5
// written to dir_ (original_ keeps it); TearDown removes the folder.
class ModelBundleTest : public testing::Test {
 protected:
  void SetUp() override;
  void TearDown() override;

  std::string WeightsPath() const;

  // Every tensor of the weights file, copied.
  std::vector<Tensor> ReadTensors() const;
  // Replaces the weights file with `tensors`, in order.
  void WriteTensors(const std::vector<Tensor>& tensors) const;

  // Rewrites the weights file after `edit` and returns the load error message (fails the test if it loads).
  std::string LoadErrorAfter(const std::function<void(std::vector<Tensor>&)>& edit) const;

  // The tensor called `name` (fails the test when absent).
  static Tensor& Find(std::vector<Tensor>& tensors, const std::string& name);

  std::filesystem::path root_;
  std::string dir_;
  std::unique_ptr<ModelBundle> original_;
};

// EXPECTs every weight buffer (and linear layer size) of `a` to equal `b`'s, naming the block or layer.
void ExpectSameWeights(const ModelWeights& a, const ModelWeights& b);

}  // namespace sparseplan::io

#endif  // SPARSEPLAN_TESTS_IO_MODEL_BUNDLE_TESTING_H_
