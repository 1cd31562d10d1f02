// The safetensors reader (declared in core/io/safetensors.h): SafetensorsFile maps a file, validates the
// whole header before exposing any tensor, and reads float tensors converted to float32.
#include "core/io/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstring>
#include <exception>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/io/safetensors_format.h"
#include "nlohmann/json.hpp"

namespace sparseplan::io {
namespace {

// Tensor bytes are exposed as-is, so the host must share the format's byte order.
static_assert(std::endian::native == std::endian::little, "safetensors data is little-endian");

using Json = nlohmann::json;
using safetensors_format::CheckedMul;
using safetensors_format::CheckedNumElements;
using safetensors_format::kMetadataKey;
using safetensors_format::Quote;
using safetensors_format::ShapeString;
using safetensors_format::TensorError;

absl::Status HeaderError(const std::string& file, absl::string_view problem) {
  return absl::InvalidArgumentError(absl::StrCat(file, ": ", problem));
}

bool IsFloat(DType d) {
  return d == DType::kF32 || d == DType::kF16 || d == DType::kBF16 || d == DType::kF64;
}

// Short rendering of an unexpected JSON value for error messages; never throws on bad UTF-8. Only flat values
// are dumped: dump() recurses, and a hostile header can nest arrays millions deep.
std::string Describe(const Json& j) {
  bool flat = j.is_primitive();
  if (j.is_array() && j.size() <= 16) {
    flat = std::all_of(j.begin(), j.end(), [](const Json& e) { return e.is_primitive(); });
  }
  if (!flat) return j.is_array() ? "an array" : "an object";
  std::string s = j.dump(-1, ' ', false, Json::error_handler_t::replace);
  if (s.size() > 64) s = s.substr(0, 61) + "...";
  return s;
}

absl::Status ParseEntry(const std::string& file, const std::string& name, const Json& entry,
                        std::span<const uint8_t> data, TensorView& view) {
  if (!entry.is_object())
    return TensorError(file, name, absl::StrCat("entry is not an object: ", Describe(entry)));
  const Json* dtype = nullptr;
  const Json* shape = nullptr;
  const Json* offsets = nullptr;
  for (auto it = entry.begin(); it != entry.end(); ++it) {
    if (it.key() == "dtype") {
      dtype = &it.value();
    } else if (it.key() == "shape") {
      shape = &it.value();
    } else if (it.key() == "data_offsets") {
      offsets = &it.value();
    } else {
      return TensorError(file, name, absl::StrCat("unknown key ", Quote(it.key())));
    }
  }
  if (dtype == nullptr) return TensorError(file, name, "missing dtype");
  if (shape == nullptr) return TensorError(file, name, "missing shape");
  if (offsets == nullptr) return TensorError(file, name, "missing data_offsets");

  if (!dtype->is_string())
    return TensorError(file, name, absl::StrCat("dtype is not a string: ", Describe(*dtype)));
  absl::StatusOr<DType> parsed = ParseDType(dtype->get_ref<const std::string&>());
  if (!parsed.ok()) return TensorError(file, name, parsed.status().message());
  view.dtype = *parsed;

  if (!shape->is_array())
    return TensorError(file, name, absl::StrCat("shape is not an array: ", Describe(*shape)));
  std::vector<uint64_t> dims;
  dims.reserve(shape->size());
  for (const Json& d : *shape) {
    if (d.is_number_unsigned()) {
      dims.push_back(d.get<uint64_t>());
    } else if (d.is_number_integer()) {
      // nlohmann stores non-negative literals as unsigned, so a signed integer here is negative.
      return TensorError(file, name, absl::StrCat("shape ", Describe(*shape), " has a negative dim"));
    } else {
      return TensorError(file, name, absl::StrCat("shape ", Describe(*shape), " has a non-integer dim"));
    }
  }
  std::optional<uint64_t> numel = CheckedNumElements(dims);
  if (!numel)
    return TensorError(file, name, absl::StrCat("shape ", ShapeString(dims), " element count overflows"));
  view.shape.assign(dims.begin(), dims.end());

  if (!offsets->is_array() || offsets->size() != 2 || !(*offsets)[0].is_number_unsigned() ||
      !(*offsets)[1].is_number_unsigned()) {
    return TensorError(
        file, name,
        absl::StrCat("data_offsets must be [begin, end] unsigned integers, got ", Describe(*offsets)));
  }
  const uint64_t begin = (*offsets)[0].get<uint64_t>();
  const uint64_t end = (*offsets)[1].get<uint64_t>();
  const std::string offsets_str = absl::StrCat("data_offsets [", begin, ", ", end, "]");
  if (begin > end) return TensorError(file, name, absl::StrCat(offsets_str, " have begin > end"));
  if (end > data.size()) {
    return TensorError(file, name,
                       absl::StrCat(offsets_str, " out of range: data buffer holds ", data.size(), " bytes"));
  }
  std::optional<uint64_t> need = CheckedMul(*numel, DTypeSize(view.dtype));
  if (!need || *need != end - begin) {
    return TensorError(file, name,
                       absl::StrCat(offsets_str, " hold ", end - begin, " bytes but shape ",
                                    ShapeString(dims), " of ", DTypeName(view.dtype), " needs ",
                                    need ? absl::StrCat(*need) : std::string("at least 2^64")));
  }
  view.bytes = data.subspan(begin, end - begin);
  return absl::OkStatus();
}

}  // namespace

int64_t TensorView::NumElements() const {
  // Unsigned arithmetic: a hand-built view with an absurd shape wraps instead of invoking UB.
  uint64_t n = 1;
  for (int64_t d : shape) n *= static_cast<uint64_t>(d);
  return static_cast<int64_t>(n);
}

absl::StatusOr<std::unique_ptr<SafetensorsFile>> SafetensorsFile::Open(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return absl::ErrnoToStatus(errno, absl::StrCat(path, ": open"));
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    absl::Status s = absl::ErrnoToStatus(errno, absl::StrCat(path, ": fstat"));
    ::close(fd);
    return s;
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return HeaderError(path, "not a regular file");
  }
  if (st.st_size == 0) {
    ::close(fd);
    // mmap rejects length 0, and an empty file cannot hold the 8-byte header length anyway.
    return HeaderError(path, "empty file (no 8-byte header length)");
  }
  const size_t size = static_cast<size_t>(st.st_size);
  void* map = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  const int mmap_errno = errno;
  ::close(fd);  // the mapping keeps the file referenced
  if (map == MAP_FAILED) return absl::ErrnoToStatus(mmap_errno, absl::StrCat(path, ": mmap"));

  std::unique_ptr<SafetensorsFile> file(new SafetensorsFile());
  file->path_ = path;
  file->map_ = map;
  file->map_size_ = size;
  absl::Status s = file->Parse(std::span<const uint8_t>(static_cast<const uint8_t*>(map), size));
  if (!s.ok()) return s;  // destructor unmaps
  return file;
}

absl::StatusOr<std::unique_ptr<SafetensorsFile>> SafetensorsFile::FromBuffer(std::span<const uint8_t> buffer,
                                                                             std::string display_name) {
  std::unique_ptr<SafetensorsFile> file(new SafetensorsFile());
  file->path_ = std::move(display_name);
  absl::Status s = file->Parse(buffer);
  if (!s.ok()) return s;
  return file;
}

SafetensorsFile::~SafetensorsFile() {
  if (map_ != nullptr) ::munmap(map_, map_size_);
}

absl::Status SafetensorsFile::Parse(std::span<const uint8_t> file) {
  const std::string& name = path_;
  if (file.empty()) return HeaderError(name, "empty file (no 8-byte header length)");
  if (file.size() < 8) {
    return HeaderError(name,
                       absl::StrCat("truncated: ", file.size(), " bytes, need 8 for the header length"));
  }
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | file[i];
  if (n > kMaxHeaderBytes) {
    return HeaderError(name, absl::StrCat("header length ", n, " too big (limit ", kMaxHeaderBytes, ")"));
  }
  if (n > file.size() - 8) {
    return HeaderError(
        name, absl::StrCat("header length ", n, " extends beyond the file (", file.size(), " bytes)"));
  }
  const char* header_begin = reinterpret_cast<const char*>(file.data() + 8);
  const std::span<const uint8_t> data = file.subspan(8 + n);

  // A hostile header must never escape as an exception: the parser, get<> and allocation can all throw.
  try {
    Json header;
    try {
      header = Json::parse(header_begin, header_begin + n);
    } catch (const Json::parse_error& e) {
      return HeaderError(name, absl::StrCat("header is not valid JSON (error at byte ", e.byte, ")"));
    }
    if (!header.is_object()) return HeaderError(name, "header is not a JSON object");

    std::vector<TensorView> tensors;
    std::map<std::string, std::string> metadata;
    tensors.reserve(header.size());
    for (auto it = header.begin(); it != header.end(); ++it) {
      if (it.key() == kMetadataKey) {
        if (!it->is_object()) return HeaderError(name, "__metadata__ is not an object");
        for (auto m = it->begin(); m != it->end(); ++m) {
          if (!m->is_string()) {
            return HeaderError(name, absl::StrCat("__metadata__ value for key ", Quote(m.key()),
                                                  " is not a string: ", Describe(*m)));
          }
          metadata.emplace(m.key(), m->get<std::string>());
        }
        continue;
      }
      TensorView view;
      view.name = it.key();
      absl::Status s = ParseEntry(name, view.name, *it, data, view);
      if (!s.ok()) return s;
      tensors.push_back(std::move(view));
    }

    // Overlap check on byte ranges; empty tensors occupy nothing and may sit anywhere.
    std::vector<const TensorView*> by_offset;
    for (const TensorView& t : tensors) {
      if (!t.bytes.empty()) by_offset.push_back(&t);
    }
    std::sort(by_offset.begin(), by_offset.end(),
              [](const TensorView* a, const TensorView* b) { return a->bytes.data() < b->bytes.data(); });
    for (size_t i = 1; i < by_offset.size(); ++i) {
      const TensorView& prev = *by_offset[i - 1];
      const TensorView& cur = *by_offset[i];
      if (cur.bytes.data() < prev.bytes.data() + prev.bytes.size()) {
        const size_t cur_begin = static_cast<size_t>(cur.bytes.data() - data.data());
        const size_t prev_begin = static_cast<size_t>(prev.bytes.data() - data.data());
        return TensorError(
            name, cur.name,
            absl::StrCat("data_offsets [", cur_begin, ", ", cur_begin + cur.bytes.size(), "] overlap tensor ",
                         Quote(prev.name), " at [", prev_begin, ", ", prev_begin + prev.bytes.size(), "]"));
      }
    }

    // nlohmann's object is a std::map, so this is already sorted; sort anyway so Find's binary search does
    // not depend on that implementation detail.
    std::sort(tensors.begin(), tensors.end(),
              [](const TensorView& a, const TensorView& b) { return a.name < b.name; });
    tensors_ = std::move(tensors);
    metadata_ = std::move(metadata);
  } catch (const std::exception& e) {
    return HeaderError(name, absl::StrCat("malformed header: ", e.what()));
  }
  return absl::OkStatus();
}

const TensorView* SafetensorsFile::Find(const std::string& name) const {
  auto it = std::lower_bound(tensors_.begin(), tensors_.end(), name,
                             [](const TensorView& t, const std::string& n) { return t.name < n; });
  if (it == tensors_.end() || it->name != name) return nullptr;
  return &*it;
}

absl::StatusOr<std::vector<float>> SafetensorsFile::ReadFloat(const std::string& name) const {
  const TensorView* view = Find(name);
  if (view == nullptr) return absl::NotFoundError(absl::StrCat(path_, ": no tensor ", Quote(name)));
  if (!IsFloat(view->dtype)) {
    return absl::InvalidArgumentError(absl::StrCat(path_, ": tensor ", Quote(name), ": dtype ",
                                                   DTypeName(view->dtype), " is not a float type"));
  }
  std::vector<float> out(view->bytes.size() / DTypeSize(view->dtype));
  ConvertToFloat(*view, out.data());
  return out;
}

void ConvertToFloat(const TensorView& view, float* out) {
  // The data buffer starts at 8 + N, which need not be aligned for any element type, so every load goes
  // through memcpy. Element count comes from the byte span, which validation made consistent with shape.
  const uint8_t* p = view.bytes.data();
  const size_t n = view.bytes.size() / DTypeSize(view.dtype);
  if (n == 0) return;
  switch (view.dtype) {
    case DType::kF32:
      std::memcpy(out, p, n * sizeof(float));
      return;
    case DType::kF16:
      for (size_t i = 0; i < n; ++i) {
        uint16_t h;
        std::memcpy(&h, p + 2 * i, 2);
        out[i] = HalfToFloat(h);
      }
      return;
    case DType::kBF16:
      for (size_t i = 0; i < n; ++i) {
        uint16_t b;
        std::memcpy(&b, p + 2 * i, 2);
        out[i] = BFloat16ToFloat(b);
      }
      return;
    case DType::kF64:
      for (size_t i = 0; i < n; ++i) {
        double d;
        std::memcpy(&d, p + 8 * i, 8);
        out[i] = static_cast<float>(d);
      }
      return;
    default:
      return;  // REQUIRES violated; leave `out` untouched.
  }
}

}  // namespace sparseplan::io
