// Helpers shared by the safetensors tests: per-process temporary paths, raw files built byte by byte (length
// prefix, header text as given, data), and parsing from an in-memory string.
#ifndef SPARSEPLAN_TESTS_IO_SAFETENSORS_TESTING_H_
#define SPARSEPLAN_TESTS_IO_SAFETENSORS_TESTING_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/io/safetensors.h"

namespace sparseplan::io {

// `name` inside a directory of the test temp dir private to this process, so parallel ctest runs of the
// test binaries cannot collide. Creates the directory.
std::string TempPath(const std::string& name);

// Writes `bytes` to `path`, replacing it; a failed write fails the test.
void WriteBytes(const std::string& path, const std::string& bytes);
// The whole file (empty when unreadable).
std::string ReadBytes(const std::string& path);

// The 8-byte little-endian header length.
std::string LengthPrefix(uint64_t n);

// A raw file: length prefix, header text as given (no padding) and `data_bytes` bytes of data.
std::string RawFile(const std::string& header, size_t data_bytes);

// SafetensorsFile::FromBuffer over `bytes`, which must outlive the result.
absl::StatusOr<std::unique_ptr<SafetensorsFile>> FromString(const std::string& bytes,
                                                            const std::string& name = "test.safetensors");

// Debian's abseil has its own string_view, which gmock's string matchers do not accept.
std::string Message(const absl::Status& s);

}  // namespace sparseplan::io

#endif  // SPARSEPLAN_TESTS_IO_SAFETENSORS_TESTING_H_
