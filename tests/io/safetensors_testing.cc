#include "tests/io/safetensors_testing.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <span>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"

namespace sparseplan::io {

std::string TempPath(const std::string& name) {
  // Per-process directory so parallel ctest runs of this binary cannot collide.
  std::filesystem::path dir =
      std::filesystem::path(testing::TempDir()) / absl::StrCat("safetensors_test_", ::getpid());
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << path;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::string LengthPrefix(uint64_t n) {
  std::string s(8, '\0');
  for (int i = 0; i < 8; ++i) s[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  return s;
}

std::string RawFile(const std::string& header, size_t data_bytes) {
  std::string data(data_bytes, '\0');
  for (size_t i = 0; i < data_bytes; ++i) data[i] = static_cast<char>(i * 7 + 1);
  return LengthPrefix(header.size()) + header + data;
}

absl::StatusOr<std::unique_ptr<SafetensorsFile>> FromString(const std::string& bytes,
                                                            const std::string& name) {
  return SafetensorsFile::FromBuffer(
      std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()), name);
}

std::string Message(const absl::Status& s) { return std::string(s.message()); }

}  // namespace sparseplan::io
