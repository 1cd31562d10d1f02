#include "server/server_flags.h"

#include <fstream>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "cli/command_line.h"
#include "nlohmann/json.hpp"

namespace sparseplan::server {
namespace {

// Flags whose value is not a ServerFlags field as such (other units, inverted sense, files to read).
struct FlagValues {
  std::string config_path, api_key_file, admin_key_file;
  std::vector<std::string> api_keys, admin_keys;
  bool no_batching = false, no_calibrate = false, quiet = false;
  std::string log_level = "info", log_format = "json";
  double idle_timeout_s = 0, drain_grace_s = 0, drain_delay_s = 0, max_chunk_ms = 0;
};

FlagValues ValuesOf(const ServerOptions& o) {
  FlagValues v;
  v.no_batching = !o.batcher.enabled;
  v.no_calibrate = !o.models.calibrate;
  v.quiet = !o.log_requests;
  v.idle_timeout_s = absl::ToDoubleSeconds(o.sessions.idle_timeout);
  v.drain_grace_s = absl::ToDoubleSeconds(o.drain_grace);
  v.drain_delay_s = absl::ToDoubleSeconds(o.drain_delay);
  v.max_chunk_ms = o.batcher.max_chunk_seconds * 1e3;
  return v;
}

// Declares every flag on `app`, bound to `f` and `v` (whose current values are the defaults shown).
void AddFlags(CLI::App& app, ServerFlags& f, FlagValues& v) {
  ServerOptions& o = f.options;
  app.add_option("--config", v.config_path, "JSON file of option defaults (keys: long flag names)");
  app.add_option("--listen", o.listen, "host:port to serve on (port 0: any free port)");
  app.add_option("--port-file", f.port_file,
                 "write the bound gRPC port to this file once serving (written last)");
  app.add_option("--http-listen", o.http_listen,
                 "host:port of the JSON gateway (\"\": off; TLS as --tls-cert)")
      ->capture_default_str();
  app.add_option("--http-port-file", f.http_port_file, "write the bound JSON gateway port to this file");
  app.add_option(
         "--http-threads", o.http_threads,
         "JSON gateway worker threads: requests handled at once (idle and slow connections hold none)")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  for (const auto& [name, seconds, help] :
       {std::tuple{"--http-header-timeout-s", &o.http_header_timeout_s,
                   "JSON gateway: a request head (and a TLS handshake) must arrive within this, else 408"},
        std::tuple{"--http-read-timeout-s", &o.http_read_timeout_s,
                   "JSON gateway: a request body must arrive within this after its head (else 408)"},
        std::tuple{"--http-keep-alive-timeout-s", &o.http_keep_alive_timeout_s,
                   "JSON gateway: idle keep-alive connections are closed after this"}}) {
    app.add_option(name, *seconds, help)->check(CLI::Range(0.1, 3600.0))->capture_default_str();
  }
  app.add_option("--http-max-connections", o.http_max_connections,
                 "JSON gateway: most open connections (further ones are closed at once)")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  app.add_option(
         "--rpc-idle-threads", o.rpc_idle_threads,
         "gRPC handler threads kept when idle (fewer: threads are created and ended per call under load)")
      ->check(CLI::Range(2, 4096))
      ->capture_default_str();
  app.add_option("--metrics-listen", o.metrics_listen,
                 "host:port of /metrics, /healthz, /readyz (plain HTTP; \"\": off)")
      ->capture_default_str();
  app.add_option("--metrics-port-file", f.metrics_port_file, "write the bound metrics port to this file");
  app.add_option("--threads", o.compute_threads, "compute threads (0: all cores)")->check(CLI::Range(0, 512));
  app.add_option("--model-repository", o.models.root, "folder of <name>/<version>/ model bundles");
  app.add_option("--default-model", o.models.default_model_dir, "bundle folder served as model 'default'");
  app.add_flag("--no-calibrate", v.no_calibrate,
               "skip timing calibration at model load (SLO predictions coarser)");
  app.add_flag("--no-batching", v.no_batching, "run every rollout job alone (for comparison)");
  app.add_option("--max-batch-rows", o.batcher.max_batch_rows, "token rows per engine call")
      ->check(CLI::Range(1, 1 << 24));
  app.add_option("--max-queue-delay-us", o.batcher.max_queue_delay_us, "max wait for a batch to fill")
      ->check(CLI::Range(0, 10000000));
  app.add_option("--max-queued-jobs", o.batcher.max_queued_jobs, "admission bound")
      ->check(CLI::Range(1, 1 << 20));
  app.add_option("--max-chunk-ms", v.max_chunk_ms,
                 "jobs predicted longer run as chunks of at most about this engine time in 99 of 100 calls "
                 "(cancellation and fair sharing act between chunks; 0: never split)")
      ->check(CLI::Range(0.0, 60000.0))
      ->capture_default_str();
  app.add_option(
         "--max-request-seconds", o.planner.imagination.max_request_seconds,
         "refuse (RESOURCE_EXHAUSTED) a request whose imagination is predicted to take longer (0: no limit)")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  app.add_option("--session-idle-timeout-s", v.idle_timeout_s, "free sessions idle this long")
      ->check(CLI::Range(1.0, 86400.0));
  app.add_option("--max-sessions", o.sessions.max_sessions, "most concurrent sessions")
      ->check(CLI::Range(1, 1 << 20));
  app.add_option(
         "--goal-cache-entries", o.planner.goal_cache.max_entries,
         "cached goal encodings of Rank/Plan session ids (LRU; idle ones expire like sessions; 0: off)")
      ->check(CLI::Range(0, 1 << 20))
      ->capture_default_str();
  app.add_option("--api-key", v.api_keys, "planning API key (repeatable; none: planning is open)");
  app.add_option("--api-key-file", v.api_key_file, "file of planning API keys, one per line");
  app.add_option("--admin-key", v.admin_keys, "admin API key for Models.Load/Unload (repeatable)");
  app.add_option("--admin-key-file", v.admin_key_file, "file of admin API keys, one per line");
  app.add_option("--tls-cert", o.tls.cert_file, "PEM certificate chain (enables TLS)");
  app.add_option("--tls-key", o.tls.key_file, "PEM private key");
  app.add_option("--tls-client-ca", o.tls.client_ca_file, "PEM CA for client certificates (mutual TLS)");
  app.add_flag("--tls-require-client-cert", o.tls.require_client_cert,
               "reject clients without a valid certificate");
  app.add_option("--tls-reload-interval-s", o.tls.reload_interval_s,
                 "seconds between checks of the certificate and key files: a rotated pair serves new "
                 "connections without a restart")
      ->check(CLI::Range(1, 86400))
      ->capture_default_str();
  app.add_flag("--allow-insecure-remote", o.allow_insecure_remote,
               "allow plaintext on a non-loopback address");
  app.add_option("--drain-grace-s", v.drain_grace_s, "seconds in-flight work may take after SIGTERM")
      ->check(CLI::Range(0.0, 3600.0));
  app.add_option("--drain-delay-s", v.drain_delay_s,
                 "after SIGTERM, seconds to keep serving while reporting not-ready, before draining")
      ->check(CLI::Range(0.0, 3600.0))
      ->capture_default_str();
  app.add_option("--max-message-bytes", o.max_message_bytes, "largest request or response")
      ->check(CLI::Range(1 << 16, 1 << 30));
  app.add_flag("--quiet", v.quiet, "no per-request log lines");
  app.add_option("--log-level", v.log_level,
                 "least severe log events written: debug, info, warning, error, off")
      ->capture_default_str();
  app.add_option("--log-format", v.log_format,
                 "json (one object per line: ts, level, msg and the event's fields) or text")
      ->capture_default_str();
  app.footer(
      "Exit status: 0 after a drain (SIGTERM or SIGINT); 2 for a usage error (an unknown flag or config key, "
      "a "
      "bad value, an unreadable config or key file, a setting refused at start such as plaintext on a "
      "non-loopback address); 1 when serving fails otherwise (a port that cannot be bound, a port file that "
      "cannot be written).");
}

// The config's keys as command-line arguments (after `program`), parsed by `app` like flags.
absl::Status ApplyConfig(CLI::App& app, const std::string& program, const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::InvalidArgumentError(absl::StrCat("--config: cannot read '", path, "'"));
  std::stringstream ss;
  ss << in.rdbuf();
  const nlohmann::json j = nlohmann::json::parse(ss.str(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat("--config: '", path, "' is not a JSON object"));
  }
  std::vector<std::string> args{program};
  for (const auto& [key, value] : j.items()) {
    if (app.get_option_no_throw("--" + key) == nullptr || key == "config" || key == "version") {
      return absl::InvalidArgumentError(absl::StrCat("--config: unknown key '", key, "'"));
    }
    auto add = [&](const nlohmann::json& item) {
      args.push_back("--" + key);
      args.push_back(item.is_string() ? item.get<std::string>() : item.dump());
    };
    if (value.is_boolean()) {
      if (value.get<bool>()) args.push_back("--" + key);
    } else if (value.is_array()) {
      for (const auto& item : value) add(item);
    } else {
      add(value);
    }
  }
  std::vector<const char*> cargv;
  for (const std::string& a : args) cargv.push_back(a.c_str());
  try {
    app.parse(static_cast<int>(cargv.size()), cargv.data());
  } catch (const CLI::ParseError& e) {
    return absl::InvalidArgumentError(absl::StrCat("--config: ", e.what()));
  }
  return absl::OkStatus();
}

// Turns the parsed flag values into options; reads the key files; checks what needs another flag.
absl::Status Finish(const FlagValues& v, ServerFlags& f) {
  ServerOptions& o = f.options;
  o.batcher.enabled = !v.no_batching;
  o.models.calibrate = !v.no_calibrate;
  o.log_requests = !v.quiet;
  o.sessions.idle_timeout = absl::Seconds(v.idle_timeout_s);
  o.batcher.max_chunk_seconds = v.max_chunk_ms * 1e-3;
  o.drain_grace = absl::Seconds(v.drain_grace_s);
  o.drain_delay = absl::Seconds(v.drain_delay_s);
  auto level = ParseLogLevel(v.log_level);
  if (!level.ok()) return absl::InvalidArgumentError(absl::StrCat("--", level.status().message()));
  auto format = ParseLogFormat(v.log_format);
  if (!format.ok()) return absl::InvalidArgumentError(absl::StrCat("--", format.status().message()));
  f.log = {*level, *format};
  if (!f.http_port_file.empty() && o.http_listen.empty()) {
    return absl::InvalidArgumentError("--http-port-file needs --http-listen");
  }
  if (!f.metrics_port_file.empty() && o.metrics_listen.empty()) {
    return absl::InvalidArgumentError("--metrics-port-file needs --metrics-listen");
  }
  o.auth.planning_keys.insert(v.api_keys.begin(), v.api_keys.end());
  o.auth.admin_keys.insert(v.admin_keys.begin(), v.admin_keys.end());
  for (const auto& [flag, file, keys] :
       {std::tuple{"--api-key-file", &v.api_key_file, &o.auth.planning_keys},
        std::tuple{"--admin-key-file", &v.admin_key_file, &o.auth.admin_keys}}) {
    if (file->empty()) continue;
    auto read = ReadKeyFile(*file, flag);
    if (!read.ok()) return read.status();
    keys->insert(read->begin(), read->end());
  }
  return absl::OkStatus();
}

}  // namespace

ServerFlags DefaultServerFlags() {
  ServerFlags f;
  f.options.metrics_listen = "127.0.0.1:9464";
  return f;
}

absl::StatusOr<std::vector<std::string>> ReadKeyFile(const std::string& path, const std::string& flag) {
  std::ifstream in(path);
  if (!in) return absl::InvalidArgumentError(absl::StrCat(flag, ": cannot read key file '", path, "'"));
  std::vector<std::string> keys;
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty() && line[0] != '#') keys.push_back(line);
  }
  return keys;
}

absl::StatusOr<ServerCommand> ParseServerFlags(const std::vector<std::string>& argv,
                                               const ServerFlags& defaults) {
  ServerCommand command;
  command.flags = defaults;
  FlagValues values = ValuesOf(defaults.options);
  CLI::App app{
      "sparseplan-server: serves world-model planning (Planner, Models, Health) over gRPC, "
      "optionally as JSON over HTTP, with Prometheus metrics and probes"};
  AddFlags(app, command.flags, values);
  cli::AddVersionFlag(app, "sparseplan-server");

  // The config is parsed first, so that the command line parsed after it wins.
  std::string config_path;
  for (size_t i = 1; i < argv.size(); ++i) {
    if (argv[i] == "--config" && i + 1 < argv.size()) config_path = argv[i + 1];
    if (argv[i].rfind("--config=", 0) == 0) config_path = argv[i].substr(9);
  }
  if (!config_path.empty()) {
    if (absl::Status st = ApplyConfig(app, argv[0], config_path); !st.ok()) return st;
  }
  std::vector<const char*> cargv;
  for (const std::string& a : argv) cargv.push_back(a.c_str());
  try {
    app.parse(static_cast<int>(cargv.size()), cargv.data());
  } catch (const CLI::CallForHelp&) {
    command.help = app.help();
    return command;
  } catch (const CLI::CallForVersion& e) {
    command.help = std::string(e.what()) + "\n";
    return command;
  } catch (const CLI::ParseError& e) {
    return absl::InvalidArgumentError(e.what());
  }
  if (absl::Status st = Finish(values, command.flags); !st.ok()) return st;
  return command;
}

}  // namespace sparseplan::server
