#include "server/log.h"

#include <memory>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "spdlog/sinks/stdout_sinks.h"
#include "spdlog/spdlog.h"

namespace sparseplan::server {
namespace {

constexpr auto kReplace = nlohmann::json::error_handler_t::replace;

spdlog::level::level_enum SpdLevel(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug:
      return spdlog::level::debug;
    case LogLevel::kInfo:
      return spdlog::level::info;
    case LogLevel::kWarning:
      return spdlog::level::warn;
    case LogLevel::kError:
      return spdlog::level::err;
    case LogLevel::kOff:
      return spdlog::level::off;
  }
  return spdlog::level::info;
}

const char* LevelName(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug:
      return "debug";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kWarning:
      return "warning";
    case LogLevel::kError:
      return "error";
    case LogLevel::kOff:
      return "off";
  }
  return "info";
}

// The process's log state: the logger (stderr, lines written whole under spdlog's sink mutex) and the
// format. Set once by InitLogging before other threads log, read-only afterwards.
struct LogState {
  std::shared_ptr<spdlog::logger> logger;
  LogFormat format = LogFormat::kJson;
};

LogState& State() {
  static LogState* state = [] {
    auto* s = new LogState;
    s->logger =
        std::make_shared<spdlog::logger>("sparseplan", std::make_shared<spdlog::sinks::stderr_sink_mt>());
    s->logger->set_pattern("%v");  // the line is formatted here (FormatLogLine), spdlog filters and writes
    s->logger->set_level(spdlog::level::info);
    s->logger->flush_on(spdlog::level::trace);  // every line at once: logs are read while the server runs
    return s;
  }();
  return *state;
}

}  // namespace

absl::StatusOr<LogLevel> ParseLogLevel(absl::string_view name) {
  const std::string n = absl::AsciiStrToLower(name);
  if (n == "debug") return LogLevel::kDebug;
  if (n == "info") return LogLevel::kInfo;
  if (n == "warning" || n == "warn") return LogLevel::kWarning;
  if (n == "error") return LogLevel::kError;
  if (n == "off") return LogLevel::kOff;
  return absl::InvalidArgumentError(
      absl::StrCat("log-level: '", name, "' is not debug, info, warning, error or off"));
}

absl::StatusOr<LogFormat> ParseLogFormat(absl::string_view name) {
  if (name == "json") return LogFormat::kJson;
  if (name == "text") return LogFormat::kText;
  return absl::InvalidArgumentError(absl::StrCat("log-format: '", name, "' is not json or text"));
}

void InitLogging(const LogOptions& options) {
  LogState& s = State();
  s.format = options.format;
  s.logger->set_level(SpdLevel(options.level));
}

std::string FormatLogLine(LogFormat format, LogLevel level, const std::string& ts, absl::string_view message,
                          const nlohmann::json& fields) {
  if (format == LogFormat::kJson) {
    nlohmann::json line = {{"ts", ts}, {"level", LevelName(level)}, {"msg", std::string(message)}};
    if (fields.is_object()) line.update(fields);
    return line.dump(-1, ' ', false, kReplace);
  }
  std::string line = absl::StrCat(ts, " ", absl::AsciiStrToUpper(LevelName(level)), " ", message);
  if (fields.is_object()) {
    for (const auto& [key, value] : fields.items()) {
      absl::StrAppend(&line, " ", key, "=",
                      value.is_string() ? value.get<std::string>() : value.dump(-1, ' ', false, kReplace));
    }
  }
  return line;
}

void Log(LogLevel level, absl::string_view message, const nlohmann::json& fields) {
  LogState& s = State();
  if (!s.logger->should_log(SpdLevel(level))) return;
  const std::string ts = absl::FormatTime("%Y-%m-%dT%H:%M:%E6SZ", absl::Now(), absl::UTCTimeZone());
  s.logger->log(SpdLevel(level), "{}", FormatLogLine(s.format, level, ts, message, fields));
}

}  // namespace sparseplan::server
