// safetensors: the weight and dataset file format (https://github.com/huggingface/safetensors).
//
// Layout: 8-byte little-endian header length N, N bytes of JSON header, then the raw data buffer.
// Header: {"name": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, ..., "__metadata__": {..}}
// with offsets relative to the start of the data buffer.
//
// The reader memory-maps the file and validates the whole header before exposing any tensor, so a
// malformed, truncated or hostile file yields an error Status, never an out-of-bounds read.
//
// Implemented by concept: safetensors.cc (the reader), safetensors_writer.cc (WriteSafetensors),
// safetensors_format.{h,cc} (the dtype table and what reader and writer share), float16.{h,cc}.
#ifndef SPARSEPLAN_CORE_IO_SAFETENSORS_H_
#define SPARSEPLAN_CORE_IO_SAFETENSORS_H_

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/io/float16.h"  // FloatToHalf, FloatToBFloat16 and back: F16/BF16 data for the writer and tests

namespace sparseplan::io {

// Element types the reader understands. Float types convert to float32 on read; integer types are
// exposed as raw bytes (datasets store frames as U8, lengths as I32/I64).
enum class DType { kF32, kF16, kBF16, kU8, kI8, kI32, kI64, kF64 };

// "F32" -> kF32 etc. Unknown names return InvalidArgument naming the dtype.
absl::StatusOr<DType> ParseDType(const std::string& name);
const char* DTypeName(DType dtype);
// Bytes per element.
size_t DTypeSize(DType dtype);

// Upper bound on the JSON header size accepted by the reader (100 MiB, as the reference library).
inline constexpr uint64_t kMaxHeaderBytes = 100ull << 20;

// One tensor inside an open file: a view into the mapping, valid while the SafetensorsFile lives.
struct TensorView {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;      // empty for a scalar
  std::span<const uint8_t> bytes;  // exactly NumElements() * DTypeSize(dtype) bytes

  int64_t NumElements() const;
};

// A read-only, memory-mapped safetensors file.
// Thread safety: immutable after Open; all const methods may be called concurrently.
class SafetensorsFile {
 public:
  // Maps `path` and validates it: header length within the file and <= kMaxHeaderBytes, header is a
  // JSON object, every entry has a known dtype, a shape of non-negative dims whose product times the
  // element size equals end - begin, offsets within the data buffer, no two tensors overlapping.
  // Errors name the file, the tensor and the problem.
  static absl::StatusOr<std::unique_ptr<SafetensorsFile>> Open(const std::string& path);

  // Same validation over an in-memory buffer that the caller keeps alive (used by the fuzz target).
  static absl::StatusOr<std::unique_ptr<SafetensorsFile>> FromBuffer(std::span<const uint8_t> buffer,
                                                                     std::string display_name);

  ~SafetensorsFile();
  SafetensorsFile(const SafetensorsFile&) = delete;
  SafetensorsFile& operator=(const SafetensorsFile&) = delete;

  const std::string& path() const { return path_; }
  // Tensors sorted by name.
  const std::vector<TensorView>& tensors() const { return tensors_; }
  // nullptr when absent.
  const TensorView* Find(const std::string& name) const;
  // The "__metadata__" string map (empty when absent).
  const std::map<std::string, std::string>& metadata() const { return metadata_; }

  // Copies a float tensor (F32, F16, BF16 or F64) converted to float32, row-major.
  // NotFound when absent; InvalidArgument for a non-float dtype.
  absl::StatusOr<std::vector<float>> ReadFloat(const std::string& name) const;

 private:
  SafetensorsFile() = default;
  absl::Status Parse(std::span<const uint8_t> file);

  std::string path_;
  void* map_ = nullptr;  // mmap base, or nullptr for FromBuffer
  size_t map_size_ = 0;
  std::vector<TensorView> tensors_;
  std::map<std::string, std::string> metadata_;
};

// Converts any float tensor view to float32 into `out` (size NumElements()). REQUIRES: float dtype.
void ConvertToFloat(const TensorView& view, float* out);

// A tensor to be written: the caller owns `data`, which must hold NumElements * DTypeSize bytes.
struct TensorToWrite {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;
  const void* data = nullptr;
};

// Writes tensors (in the given order) plus optional string metadata to `path` atomically (a temporary
// file renamed into place). Data is written in the dtype given (convert with FloatToHalf /
// FloatToBFloat16 first to store F16/BF16). Errors name the path and the tensor.
absl::Status WriteSafetensors(const std::string& path, const std::vector<TensorToWrite>& tensors,
                              const std::map<std::string, std::string>& metadata = {});

}  // namespace sparseplan::io

#endif  // SPARSEPLAN_CORE_IO_SAFETENSORS_H_
