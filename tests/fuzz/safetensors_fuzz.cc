// libFuzzer target for the safetensors reader: any input must yield an error Status or views that lie
// entirely inside the input. Touching every viewed byte lets ASan flag a view that escapes the buffer.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <vector>

#include "core/io/safetensors.h"

namespace {

bool IsFloat(sparseplan::io::DType d) {
  using sparseplan::io::DType;
  return d == DType::kF32 || d == DType::kF16 || d == DType::kBF16 || d == DType::kF64;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using sparseplan::io::SafetensorsFile;
  auto file = SafetensorsFile::FromBuffer(std::span<const uint8_t>(data, size), "fuzz.safetensors");
  if (!file.ok()) return 0;

  // volatile so the reads cannot be optimized away.
  volatile uint64_t sink = 0;
  for (const auto& t : (*file)->tensors()) {
    // The contract: a view holds exactly NumElements * DTypeSize bytes.
    if (static_cast<uint64_t>(t.NumElements()) * sparseplan::io::DTypeSize(t.dtype) != t.bytes.size())
      abort();
    if ((*file)->Find(t.name) != &t) abort();
    uint64_t sum = 0;
    for (uint8_t b : t.bytes) sum += b;
    sink = sink + sum;
    if (IsFloat(t.dtype)) {
      auto values = (*file)->ReadFloat(t.name);
      if (!values.ok() || values->size() != static_cast<size_t>(t.NumElements())) abort();
      for (float v : *values) sink = sink + (v == v ? 1 : 0);
    }
  }
  for (const auto& [k, v] : (*file)->metadata()) sink = sink + k.size() + v.size();
  return 0;
}
