#include "core/io/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <optional>
#include <set>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "nlohmann/json.hpp"

namespace sparseplan::io {
namespace {

// Tensor bytes are exposed as-is, so the host must share the format's byte order.
static_assert(std::endian::native == std::endian::little, "safetensors data is little-endian");

using Json = nlohmann::json;

constexpr const char* kMetadataKey = "__metadata__";

// Names come from untrusted headers; escape control bytes so an error message stays one readable line.
std::string Quote(const std::string& s) { return absl::StrCat("'", absl::Utf8SafeCHexEscape(s), "'"); }

absl::Status HeaderError(const std::string& file, absl::string_view problem) {
  return absl::InvalidArgumentError(absl::StrCat(file, ": ", problem));
}

absl::Status TensorError(const std::string& file, const std::string& tensor, absl::string_view problem) {
  return absl::InvalidArgumentError(absl::StrCat(file, ": tensor ", Quote(tensor), ": ", problem));
}

// Product of dims with overflow detection; nullopt when a running product leaves int64 range (the reference
// library rejects such shapes too, and TensorView::NumElements relies on it never overflowing).
std::optional<uint64_t> CheckedNumElements(std::span<const uint64_t> dims) {
  uint64_t n = 1;
  for (uint64_t d : dims) {
    if (d > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) return std::nullopt;
    if (d != 0 && n > static_cast<uint64_t>(std::numeric_limits<int64_t>::max()) / d) return std::nullopt;
    n *= d;
  }
  return n;
}

std::optional<uint64_t> CheckedMul(uint64_t a, uint64_t b) {
  if (a != 0 && b > std::numeric_limits<uint64_t>::max() / a) return std::nullopt;
  return a * b;
}

template <typename T>
std::string ShapeString(const std::vector<T>& shape) {
  return absl::StrCat("[", absl::StrJoin(shape, ", "), "]");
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

float BitsToFloat(uint32_t u) { return std::bit_cast<float>(u); }
uint32_t FloatToBits(float f) { return std::bit_cast<uint32_t>(f); }

}  // namespace

absl::StatusOr<DType> ParseDType(const std::string& name) {
  static constexpr std::pair<const char*, DType> kNames[] = {
      {"F32", DType::kF32}, {"F16", DType::kF16}, {"BF16", DType::kBF16}, {"U8", DType::kU8},
      {"I8", DType::kI8},   {"I32", DType::kI32}, {"I64", DType::kI64},   {"F64", DType::kF64},
  };
  for (const auto& [n, d] : kNames) {
    if (name == n) return d;
  }
  return absl::InvalidArgumentError(absl::StrCat("unknown dtype ", Quote(name)));
}

const char* DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kF32:
      return "F32";
    case DType::kF16:
      return "F16";
    case DType::kBF16:
      return "BF16";
    case DType::kU8:
      return "U8";
    case DType::kI8:
      return "I8";
    case DType::kI32:
      return "I32";
    case DType::kI64:
      return "I64";
    case DType::kF64:
      return "F64";
  }
  return "?";
}

size_t DTypeSize(DType dtype) {
  switch (dtype) {
    case DType::kU8:
    case DType::kI8:
      return 1;
    case DType::kF16:
    case DType::kBF16:
      return 2;
    case DType::kF32:
    case DType::kI32:
      return 4;
    case DType::kI64:
    case DType::kF64:
      return 8;
  }
  return 1;
}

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

uint16_t FloatToHalf(float f) {
  const uint32_t x = FloatToBits(f);
  const uint16_t sign = static_cast<uint16_t>((x >> 16) & 0x8000);
  const uint32_t a = x & 0x7fffffff;
  if (a >= 0x7f800000) {
    if (a == 0x7f800000) return sign | 0x7c00;
    // Keep the top payload bits but force the quiet bit, so a NaN can never collapse into infinity.
    return static_cast<uint16_t>(sign | 0x7e00 | ((a >> 13) & 0x3ff));
  }
  if (a >= 0x477ff000) return sign | 0x7c00;  // >= 65520 rounds (ties-to-even) past 65504 to infinity
  if (a >= 0x38800000) {                      // normal half: |f| >= 2^-14
    uint32_t h = ((((a >> 23) - 127 + 15) << 10) | ((a >> 13) & 0x3ff));
    const uint32_t rem = a & 0x1fff;
    if (rem > 0x1000 || (rem == 0x1000 && (h & 1))) ++h;  // a mantissa carry bumps the exponent, as it should
    return static_cast<uint16_t>(sign | h);
  }
  if (a <= 0x33000000) return sign;  // <= 2^-25: ties to even give zero
  // Subnormal half: value / 2^-24 = mantissa * 2^(exp - 126), with shift in [14, 24].
  const uint32_t mant = (a & 0x7fffff) | 0x800000;
  const uint32_t shift = 126 - (a >> 23);
  uint32_t h = mant >> shift;
  const uint32_t rem = mant & ((1u << shift) - 1);
  const uint32_t half = 1u << (shift - 1);
  if (rem > half || (rem == half && (h & 1))) ++h;  // may round up into the smallest normal (0x0400)
  return static_cast<uint16_t>(sign | h);
}

float HalfToFloat(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000) << 16;
  const uint32_t e = (h >> 10) & 0x1f;
  const uint32_t m = h & 0x3ff;
  if (e == 0) {
    // Zero or subnormal: m * 2^-24 is exact in float.
    const float v = std::ldexp(static_cast<float>(m), -24);
    return sign ? -v : v;
  }
  if (e == 31) return BitsToFloat(sign | 0x7f800000 | (m << 13));
  return BitsToFloat(sign | ((e - 15 + 127) << 23) | (m << 13));
}

uint16_t FloatToBFloat16(float f) {
  const uint32_t x = FloatToBits(f);
  // Rounding could carry a NaN's payload into infinity; keep it NaN by forcing the quiet bit instead.
  if ((x & 0x7fffffff) > 0x7f800000) return static_cast<uint16_t>((x >> 16) | 0x0040);
  const uint32_t lsb = (x >> 16) & 1;
  return static_cast<uint16_t>((x + 0x7fff + lsb) >> 16);
}

float BFloat16ToFloat(uint16_t b) { return BitsToFloat(static_cast<uint32_t>(b) << 16); }

}  // namespace sparseplan::io
