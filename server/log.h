// The server's log: one spdlog logger on stderr, with levels and two formats. JSON (the default, for log
// collectors): one object per line with "ts", "level" and "msg" plus the event's own fields (a request's
// method, peer, code, timings). Text (for a terminal): "<ts> <LEVEL> <msg> key=value ...".
//
// Thread-safe after InitLogging: every transport thread logs through it. No other code in server/ writes
// to stderr.
#ifndef SPARSEPLAN_SERVER_LOG_H_
#define SPARSEPLAN_SERVER_LOG_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "nlohmann/json.hpp"

namespace sparseplan::server {

enum class LogLevel { kDebug, kInfo, kWarning, kError, kOff };
enum class LogFormat { kJson, kText };

struct LogOptions {
  LogLevel level = LogLevel::kInfo;     // events below it are not written
  LogFormat format = LogFormat::kJson;  // one JSON object per line, or text
};

// "debug", "info", "warning" (or "warn"), "error", "off"; InvalidArgument naming --log-level otherwise.
absl::StatusOr<LogLevel> ParseLogLevel(absl::string_view name);
// "json" or "text"; InvalidArgument naming --log-format otherwise.
absl::StatusOr<LogFormat> ParseLogFormat(absl::string_view name);

// Sets the level and format of every later Log call. Call once, early in main, before threads log;
// without it the log is JSON at info.
void InitLogging(const LogOptions& options);

// Writes one event if `level` is enabled: `message` and `fields` (an object; its keys must not be "ts",
// "level" or "msg"). Invalid UTF-8 in strings from clients (session ids, model names) is replaced.
void Log(LogLevel level, absl::string_view message, const nlohmann::json& fields = nlohmann::json::object());

// One event as its line (no newline), at time `ts` (RFC 3339, UTC): what Log writes. For tests.
std::string FormatLogLine(LogFormat format, LogLevel level, const std::string& ts, absl::string_view message,
                          const nlohmann::json& fields);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_LOG_H_
