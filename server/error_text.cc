#include "server/error_text.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace sparseplan::server {

std::string ErrorValue(std::string_view value) {
  std::string out = "'";
  const std::string_view shown = value.substr(0, kMaxEchoedBytes);
  for (unsigned char c : shown) {
    if (c >= 0x20 && c < 0x7f && c != '\\' && c != '\'') {
      out.push_back(static_cast<char>(c));
    } else {
      absl::StrAppendFormat(&out, "\\x%02x", c);
    }
  }
  out.push_back('\'');
  if (value.size() > shown.size()) absl::StrAppend(&out, "... (", value.size(), " bytes)");
  return out;
}

}  // namespace sparseplan::server
