#include "server/json_mapping.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "google/protobuf/util/json_util.h"
#include "nlohmann/json.hpp"
#include "server/error_text.h"
#include "server/status_mapping.h"

namespace sparseplan::server {

absl::Status ParseJsonBody(const std::string& body, google::protobuf::Message* message) {
  if (body.find_first_not_of(" \t\r\n") == std::string::npos) {
    return absl::InvalidArgumentError("request body: empty; send a JSON object ({} for no fields)");
  }
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(body, message, options);
  if (status.ok()) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("request body: ", BoundedMessage(status.message().as_string())));
}

absl::StatusOr<std::string> PrintJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  std::string out;
  const auto status = google::protobuf::util::MessageToJsonString(message, &out, options);
  if (!status.ok()) {
    return absl::InternalError(absl::StrCat("response: cannot print ", message.GetTypeName(),
                                            " as JSON: ", status.message().as_string()));
  }
  return out;
}

std::string StatusJson(const absl::Status& status) {
  // Ordered as google.rpc.Status and its details declare their fields ("@type" first), for readers.
  using Json = nlohmann::ordered_json;
  const StatusDetails d = DetailsOf(status);
  Json details = Json::array();
  if (d.retry_delay_ms >= 0) {
    details.push_back({{"@type", "type.googleapis.com/google.rpc.RetryInfo"},
                       {"retryDelay", DurationJson(d.retry_delay_ms)}});
  }
  if (!d.field.empty()) {
    const Json violation = {{"field", d.field}, {"description", d.description}};
    details.push_back({{"@type", "type.googleapis.com/google.rpc.BadRequest"},
                       {"fieldViolations", Json::array({violation})}});
  }
  const Json body = {{"code", static_cast<int>(status.code())},
                     {"message", std::string(status.message())},
                     {"details", details}};
  // Replace, not throw, on invalid UTF-8: messages may quote client input.
  return body.dump(-1, ' ', false, Json::error_handler_t::replace);
}

std::string DurationJson(int64_t ms) {
  if (ms % 1000 == 0) return absl::StrCat(ms / 1000, "s");
  return absl::StrFormat("%d.%03ds", ms / 1000, ms % 1000);
}

int64_t RetryAfterSeconds(const absl::Status& status) {
  const int64_t ms = RetryAfterMs(status);
  return ms < 0 ? -1 : (ms + 999) / 1000;
}

}  // namespace sparseplan::server
