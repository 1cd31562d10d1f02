#include "server/error_text.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace sparseplan::server {

namespace {

// Appends the first max_bytes of text, escaped, then "... (N bytes)" when text was longer; `quote` is
// escaped too (and written around the text when not 0).
void AppendBounded(std::string_view text, size_t max_bytes, char quote, std::string* out) {
  if (quote != 0) out->push_back(quote);
  const std::string_view shown = text.substr(0, max_bytes);
  for (unsigned char c : shown) {
    if (c >= 0x20 && c < 0x7f && c != '\\' && c != quote) {
      out->push_back(static_cast<char>(c));
    } else {
      absl::StrAppendFormat(out, "\\x%02x", c);
    }
  }
  if (quote != 0) out->push_back(quote);
  if (text.size() > shown.size()) absl::StrAppend(out, "... (", text.size(), " bytes)");
}

}  // namespace

std::string ErrorValue(std::string_view value) {
  std::string out;
  AppendBounded(value, kMaxEchoedBytes, '\'', &out);
  return out;
}

std::string BoundedMessage(std::string_view message) {
  std::string out;
  AppendBounded(message, kMaxQuotedMessageBytes, 0, &out);
  return out;
}

FieldAndProblem FieldNamedBy(std::string_view message) {
  const size_t colon = message.find(": ");
  if (colon == std::string_view::npos || colon == 0) return {};
  const std::string_view field = message.substr(0, colon);
  if (!absl::ascii_isalpha(static_cast<unsigned char>(field[0]))) return {};
  for (char c : field) {
    if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '.' && c != '-' && c != '[' &&
        c != ']') {
      return {};
    }
  }
  return {field, message.substr(colon + 2)};
}

}  // namespace sparseplan::server
