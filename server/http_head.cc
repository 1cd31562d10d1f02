#include "server/http_head.h"

#include <algorithm>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "server/error_text.h"

namespace sparseplan::server {

size_t RequestHeadLength(std::string_view bytes) {
  // The first empty line: "\n\n" or "\n\r\n" (CRLF CRLF ends in the latter).
  for (size_t i = bytes.find('\n'); i != std::string_view::npos; i = bytes.find('\n', i + 1)) {
    if (i + 1 < bytes.size() && bytes[i + 1] == '\n') return i + 2;
    if (i + 2 < bytes.size() && bytes[i + 1] == '\r' && bytes[i + 2] == '\n') return i + 3;
  }
  return 0;
}

namespace {

// Debian's Abseil has its own string_view; error_text takes the standard one.
std::string Shown(absl::string_view v) { return ErrorValue(std::string_view(v.data(), v.size())); }

}  // namespace

absl::Status CheckRequestHead(std::string_view head_text, size_t max_body_bytes) {
  const absl::string_view head(head_text.data(), head_text.size());
  std::vector<absl::string_view> lines = absl::StrSplit(head, '\n');
  if (lines.empty()) return absl::InvalidArgumentError("request line: missing");
  const absl::string_view request_line = absl::StripTrailingAsciiWhitespace(lines[0]);
  const std::vector<absl::string_view> parts = absl::StrSplit(request_line, ' ', absl::SkipEmpty());
  if (parts.size() != 3 || !absl::StartsWith(parts[2], "HTTP/1.")) {
    return absl::InvalidArgumentError(
        absl::StrCat("request line: expected 'METHOD TARGET HTTP/1.x', got ", Shown(request_line)));
  }
  std::string content_length;
  bool has_length = false, chunked = false;
  for (size_t i = 1; i < lines.size(); ++i) {
    const absl::string_view line = absl::StripTrailingAsciiWhitespace(lines[i]);
    if (line.empty()) continue;
    const size_t colon = line.find(':');
    if (colon == absl::string_view::npos || colon == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("header line ", i, ": no 'Name: value' (", Shown(line), ")"));
    }
    const absl::string_view name = line.substr(0, colon);
    const absl::string_view value = absl::StripAsciiWhitespace(line.substr(colon + 1));
    if (name.back() == ' ' || name.back() == '\t') {
      return absl::InvalidArgumentError(
          absl::StrCat("header ", Shown(name), ": whitespace before the colon"));
    }
    if (absl::EqualsIgnoreCase(name, "Content-Length")) {
      if (value.empty() || value.size() > 18 ||
          !std::all_of(value.begin(), value.end(), [](char c) { return c >= '0' && c <= '9'; })) {
        return absl::InvalidArgumentError(
            absl::StrCat("Content-Length: ", Shown(value), " is not a number of bytes"));
      }
      if (has_length && value != content_length) {
        return absl::InvalidArgumentError(absl::StrCat("Content-Length: given twice with different values (",
                                                       content_length, " and ", value, ")"));
      }
      has_length = true;
      content_length = std::string(value);
    } else if (absl::EqualsIgnoreCase(name, "Transfer-Encoding")) {
      if (!absl::EqualsIgnoreCase(value, "chunked")) {
        return absl::InvalidArgumentError(
            absl::StrCat("Transfer-Encoding: ", Shown(value), " is not supported (only chunked)"));
      }
      chunked = true;
    }
  }
  if (has_length && chunked) {
    return absl::InvalidArgumentError("Content-Length: not allowed together with Transfer-Encoding");
  }
  if (has_length && std::stoull(content_length) > max_body_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat("request body: ", content_length,
                                                     " bytes is larger than the limit of ", max_body_bytes,
                                                     " bytes (--max-message-bytes)"));
  }
  return absl::OkStatus();
}

namespace {

// The value of header `name` in a head ("" when absent); the first line (request line) is skipped.
absl::string_view HeaderValue(absl::string_view head, absl::string_view name) {
  bool first = true;
  for (absl::string_view line : absl::StrSplit(head, '\n')) {
    if (std::exchange(first, false)) continue;
    line = absl::StripTrailingAsciiWhitespace(line);
    const size_t colon = line.find(':');
    if (colon != absl::string_view::npos && absl::EqualsIgnoreCase(line.substr(0, colon), name)) {
      return absl::StripAsciiWhitespace(line.substr(colon + 1));
    }
  }
  return {};
}

// The length of a complete chunked body at the start of `rest`, nullopt while incomplete; the scan
// starts at *scanned (a chunk's size line) and leaves there the start of the first incomplete chunk.
std::optional<size_t> ChunkedLength(absl::string_view rest, size_t* scanned) {
  size_t at = *scanned;
  for (;;) {
    const size_t eol = rest.find('\n', at);
    if (eol == absl::string_view::npos) return std::nullopt;
    absl::string_view size_line = rest.substr(at, eol - at);
    size_line = size_line.substr(0, std::min(size_line.find(';'), size_line.size()));  // chunk extensions
    size_line = absl::StripAsciiWhitespace(size_line);
    size_t size = 0;
    if (size_line.empty() || size_line.size() > 15) return rest.size();  // malformed: the parser refuses it
    for (char c : size_line) {
      const int digit = absl::ascii_isdigit(c)    ? c - '0'
                        : absl::ascii_isxdigit(c) ? (absl::ascii_tolower(c) - 'a' + 10)
                                                  : -1;
      if (digit < 0) return rest.size();
      size = size * 16 + static_cast<size_t>(digit);
    }
    at = eol + 1;
    if (size == 0) {  // trailers, then an empty line
      for (;;) {
        const size_t end = rest.find('\n', at);
        if (end == absl::string_view::npos) return std::nullopt;
        const bool empty = absl::StripTrailingAsciiWhitespace(rest.substr(at, end - at)).empty();
        at = end + 1;
        if (empty) return at;
      }
    }
    at += size;  // the data, then its line end
    const size_t end = rest.find('\n', at);
    if (at > rest.size() || end == absl::string_view::npos) return std::nullopt;
    at = end + 1;
    *scanned = at;
  }
}

}  // namespace

std::optional<size_t> BufferedBodyLength(std::string_view head_text, std::string_view rest_text,
                                         size_t* scanned) {
  const absl::string_view head(head_text.data(), head_text.size());
  const absl::string_view rest(rest_text.data(), rest_text.size());
  if (absl::EqualsIgnoreCase(HeaderValue(head, "Transfer-Encoding"), "chunked")) {
    size_t from_start = 0;
    return ChunkedLength(rest, scanned != nullptr ? scanned : &from_start);
  }
  const absl::string_view length = HeaderValue(head, "Content-Length");
  if (length.empty()) return 0;
  const size_t n = std::stoull(std::string(length));  // checked by CheckRequestHead
  if (rest.size() < n) return std::nullopt;
  return n;
}

}  // namespace sparseplan::server
