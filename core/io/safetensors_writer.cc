// WriteSafetensors (declared in core/io/safetensors.h): the header in the caller's order, padded so the data
// buffer is 8-byte aligned, written beside the target and renamed into place.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <exception>
#include <limits>
#include <optional>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/io/safetensors.h"
#include "core/io/safetensors_format.h"
#include "nlohmann/json.hpp"

namespace sparseplan::io {
namespace {

using safetensors_format::CheckedMul;
using safetensors_format::CheckedNumElements;
using safetensors_format::kMetadataKey;
using safetensors_format::Quote;
using safetensors_format::ShapeString;
using safetensors_format::TensorError;

absl::Status WriteAll(int fd, const void* data, size_t size) {
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    ssize_t n = ::write(fd, p, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return absl::ErrnoToStatus(errno, "write");
    }
    p += n;
    size -= static_cast<size_t>(n);
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status WriteSafetensors(const std::string& path, const std::vector<TensorToWrite>& tensors,
                              const std::map<std::string, std::string>& metadata) {
  // Keep the caller's order in the header too, so files diff and inspect naturally.
  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  if (!metadata.empty()) {
    nlohmann::ordered_json meta = nlohmann::ordered_json::object();
    for (const auto& [k, v] : metadata) meta[k] = v;
    header[kMetadataKey] = std::move(meta);
  }
  std::vector<uint64_t> sizes;
  sizes.reserve(tensors.size());
  std::set<std::string> seen;
  uint64_t offset = 0;
  for (const TensorToWrite& t : tensors) {
    if (t.name == kMetadataKey) return TensorError(path, t.name, "name is reserved for metadata");
    if (!seen.insert(t.name).second) return TensorError(path, t.name, "duplicate tensor name");
    std::vector<uint64_t> dims;
    for (int64_t d : t.shape) {
      if (d < 0)
        return TensorError(path, t.name, absl::StrCat("shape ", ShapeString(t.shape), " has a negative dim"));
      dims.push_back(static_cast<uint64_t>(d));
    }
    std::optional<uint64_t> numel = CheckedNumElements(dims);
    std::optional<uint64_t> bytes = numel ? CheckedMul(*numel, DTypeSize(t.dtype)) : std::nullopt;
    if (!bytes || *bytes > std::numeric_limits<uint64_t>::max() - offset) {
      return TensorError(path, t.name, absl::StrCat("shape ", ShapeString(t.shape), " is too large"));
    }
    if (*bytes > 0 && t.data == nullptr) return TensorError(path, t.name, "data is null");
    header[t.name] = {
        {"dtype", DTypeName(t.dtype)}, {"shape", t.shape}, {"data_offsets", {offset, offset + *bytes}}};
    offset += *bytes;
    sizes.push_back(*bytes);
  }

  std::string json;
  try {
    json = header.dump();
  } catch (const std::exception& e) {
    // Only invalid UTF-8 in a name or metadata string can make dump() fail.
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot encode header: ", e.what()));
  }
  // Pad with spaces (valid JSON whitespace) so the data buffer is 8-byte aligned in the file, and hence in
  // the page-aligned mapping; readers elsewhere may then use aligned loads.
  json.append((8 - json.size() % 8) % 8, ' ');
  if (json.size() > kMaxHeaderBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": header of ", json.size(), " bytes exceeds the limit of ", kMaxHeaderBytes));
  }
  std::string prefix(8, '\0');
  const uint64_t n = json.size();
  for (int i = 0; i < 8; ++i) prefix[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  prefix += json;

  // Write beside the target and rename, so readers (possibly mmapping the old file) never see a partial file.
  const std::string tmp = absl::StrCat(path, ".tmp.", ::getpid());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return absl::ErrnoToStatus(errno, absl::StrCat(path, ": cannot create ", tmp));
  absl::Status s = WriteAll(fd, prefix.data(), prefix.size());
  for (size_t i = 0; s.ok() && i < tensors.size(); ++i) {
    if (sizes[i] > 0) {
      s = WriteAll(fd, tensors[i].data, sizes[i]);
      if (!s.ok())
        s = absl::Status(s.code(), absl::StrCat("tensor ", Quote(tensors[i].name), ": ", s.message()));
    }
  }
  if (s.ok() && ::fsync(fd) != 0) s = absl::ErrnoToStatus(errno, "fsync");
  if (::close(fd) != 0 && s.ok()) s = absl::ErrnoToStatus(errno, "close");
  if (s.ok() && ::rename(tmp.c_str(), path.c_str()) != 0) s = absl::ErrnoToStatus(errno, "rename");
  if (!s.ok()) {
    ::unlink(tmp.c_str());
    return absl::Status(s.code(), absl::StrCat(path, ": ", s.message()));
  }
  return absl::OkStatus();
}

}  // namespace sparseplan::io
