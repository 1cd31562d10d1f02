// sparseplan-server: the planning server. Flags override the JSON --config file; see --help.
#include <malloc.h>
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "CLI/CLI.hpp"
#include "nlohmann/json.hpp"
#include "server/planning_server.h"

namespace {

int g_signal_pipe[2] = {-1, -1};

void OnSignal(int) {
  const char c = 1;
  [[maybe_unused]] ssize_t n = write(g_signal_pipe[1], &c, 1);
}

// Writes the port next to `path` and renames it into place, so a reader never sees a partial file.
bool WritePortFile(const std::string& path, int port) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << port << "\n";
    if (!out) return false;
  }
  return std::rename(tmp.c_str(), path.c_str()) == 0;
}

std::vector<std::string> ReadKeyFile(const std::string& path, bool* ok) {
  std::vector<std::string> keys;
  std::ifstream in(path);
  *ok = static_cast<bool>(in);
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty() && line[0] != '#') keys.push_back(line);
  }
  return keys;
}

}  // namespace

int main(int argc, char** argv) {
  // Debian builds Abseil without NDEBUG, which turns on Mutex deadlock detection: every Lock then
  // updates a process-wide lock graph under a global mutex (measured: ~5% of the gRPC threads' time
  // under load). Tests keep it on; the binaries turn it off.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  using sparseplan::server::ServerOptions;
  ServerOptions o;
#ifdef SPARSEPLAN_MODELS_DIR
  o.models.default_model_dir = std::string(SPARSEPLAN_MODELS_DIR) + "/pointmaze";
#endif
  std::string config_path, port_file, http_port_file, metrics_port_file, api_key_file, admin_key_file;
  std::vector<std::string> api_keys, admin_keys;
  bool no_batching = false, no_calibrate = false, quiet = false;
  double idle_timeout_s = 300, drain_grace_s = 10, drain_delay_s = 0;
  double max_chunk_ms = o.batcher.max_chunk_seconds * 1e3;
  o.metrics_listen = "127.0.0.1:9464";

  // A JSON config supplies defaults; flags given on the command line win. The config's keys are the
  // long flag names without dashes ("listen", "max-batch-rows", ...).
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) config_path = argv[i + 1];
    if (a.rfind("--config=", 0) == 0) config_path = a.substr(9);
  }

  CLI::App app{
      "sparseplan-server: serves world-model planning (Planner, Models, Health) over gRPC, "
      "optionally as JSON over HTTP, with Prometheus metrics and probes"};
  app.add_option("--config", config_path, "JSON file of option defaults (keys: long flag names)");
  app.add_option("--listen", o.listen, "host:port to serve on (port 0: any free port)");
  app.add_option("--port-file", port_file,
                 "write the bound gRPC port to this file once serving (written last)");
  app.add_option("--http-listen", o.http_listen,
                 "host:port of the JSON gateway (\"\": off; TLS as --tls-cert)")
      ->capture_default_str();
  app.add_option("--http-port-file", http_port_file, "write the bound JSON gateway port to this file");
  app.add_option("--http-threads", o.http_threads,
                 "JSON gateway worker threads: requests handled at once (idle and slow connections hold none)")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  app.add_option("--http-header-timeout-s", o.http_header_timeout_s,
                 "JSON gateway: a request head (and a TLS handshake) must arrive within this, else 408")
      ->check(CLI::Range(0.1, 3600.0))
      ->capture_default_str();
  app.add_option("--http-read-timeout-s", o.http_read_timeout_s,
                 "JSON gateway: a request body must arrive within this after its head (else 408)")
      ->check(CLI::Range(0.1, 3600.0))
      ->capture_default_str();
  app.add_option("--http-keep-alive-timeout-s", o.http_keep_alive_timeout_s,
                 "JSON gateway: idle keep-alive connections are closed after this")
      ->check(CLI::Range(0.1, 3600.0))
      ->capture_default_str();
  app.add_option("--http-max-connections", o.http_max_connections,
                 "JSON gateway: most open connections (further ones are closed at once)")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  app.add_option("--rpc-idle-threads", o.rpc_idle_threads,
                 "gRPC handler threads kept when idle (fewer: threads are created and ended per call under load)")
      ->check(CLI::Range(2, 4096))
      ->capture_default_str();
  app.add_option("--metrics-listen", o.metrics_listen,
                 "host:port of /metrics, /healthz, /readyz (plain HTTP; \"\": off)")
      ->capture_default_str();
  app.add_option("--metrics-port-file", metrics_port_file, "write the bound metrics port to this file");
  app.add_option("--threads", o.compute_threads, "compute threads (0: all cores)")->check(CLI::Range(0, 512));
  app.add_option("--model-repository", o.models.root, "folder of <name>/<version>/ model bundles");
  app.add_option("--default-model", o.models.default_model_dir, "bundle folder served as model 'default'");
  app.add_flag("--no-calibrate", no_calibrate, "skip timing calibration at model load (SLO predictions coarser)");
  app.add_flag("--no-batching", no_batching, "run every rollout job alone (for comparison)");
  app.add_option("--max-batch-rows", o.batcher.max_batch_rows, "token rows per engine call")->check(CLI::Range(1, 1 << 24));
  app.add_option("--max-queue-delay-us", o.batcher.max_queue_delay_us, "max wait for a batch to fill")
      ->check(CLI::Range(0, 10000000));
  app.add_option("--max-queued-jobs", o.batcher.max_queued_jobs, "admission bound")->check(CLI::Range(1, 1 << 20));
  app.add_option("--max-chunk-ms", max_chunk_ms,
                 "jobs predicted longer run as chunks of at most about this engine time in 99 of 100 calls "
                 "(cancellation and fair sharing act between chunks; 0: never split)")
      ->check(CLI::Range(0.0, 60000.0))
      ->capture_default_str();
  app.add_option("--max-request-seconds", o.planner.max_request_seconds,
                 "refuse (RESOURCE_EXHAUSTED) a request whose imagination is predicted to take longer (0: no limit)")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  app.add_option("--session-idle-timeout-s", idle_timeout_s, "free sessions idle this long")->check(CLI::Range(1.0, 86400.0));
  app.add_option("--max-sessions", o.sessions.max_sessions, "most concurrent sessions")->check(CLI::Range(1, 1 << 20));
  app.add_option("--goal-cache-entries", o.planner.goal_cache.max_entries,
                 "cached goal encodings of Rank/Plan session ids (LRU; idle ones expire like sessions; 0: off)")
      ->check(CLI::Range(0, 1 << 20))
      ->capture_default_str();
  app.add_option("--api-key", api_keys, "planning API key (repeatable; none: planning is open)");
  app.add_option("--api-key-file", api_key_file, "file of planning API keys, one per line");
  app.add_option("--admin-key", admin_keys, "admin API key for Models.Load/Unload (repeatable)");
  app.add_option("--admin-key-file", admin_key_file, "file of admin API keys, one per line");
  app.add_option("--tls-cert", o.tls.cert_file, "PEM certificate chain (enables TLS)");
  app.add_option("--tls-key", o.tls.key_file, "PEM private key");
  app.add_option("--tls-client-ca", o.tls.client_ca_file, "PEM CA for client certificates (mutual TLS)");
  app.add_flag("--tls-require-client-cert", o.tls.require_client_cert, "reject clients without a valid certificate");
  app.add_flag("--allow-insecure-remote", o.allow_insecure_remote, "allow plaintext on a non-loopback address");
  app.add_option("--drain-grace-s", drain_grace_s, "seconds in-flight work may take after SIGTERM")
      ->check(CLI::Range(0.0, 3600.0));
  app.add_option("--drain-delay-s", drain_delay_s,
                 "after SIGTERM, seconds to keep serving while reporting not-ready, before draining")
      ->check(CLI::Range(0.0, 3600.0))
      ->capture_default_str();
  app.add_option("--max-message-bytes", o.max_message_bytes, "largest request or response")
      ->check(CLI::Range(1 << 16, 1 << 30));
  app.add_flag("--quiet", quiet, "no per-request log lines");

  if (!config_path.empty()) {
    std::ifstream in(config_path);
    if (!in) {
      std::cerr << "sparseplan-server: --config: cannot read '" << config_path << "'\n";
      return 2;
    }
    std::stringstream ss;
    ss << in.rdbuf();
    nlohmann::json j = nlohmann::json::parse(ss.str(), nullptr, false);
    if (j.is_discarded() || !j.is_object()) {
      std::cerr << "sparseplan-server: --config: '" << config_path << "' is not a JSON object\n";
      return 2;
    }
    // Feed the config through the same parser as flags, so it is validated identically.
    std::vector<std::string> args;
    for (auto& [key, value] : j.items()) {
      CLI::Option* opt = app.get_option_no_throw("--" + key);
      if (opt == nullptr || key == "config") {
        std::cerr << "sparseplan-server: --config: unknown key '" << key << "'\n";
        return 2;
      }
      auto add = [&](const nlohmann::json& v) {
        args.push_back("--" + key);
        args.push_back(v.is_string() ? v.get<std::string>() : v.dump());
      };
      if (value.is_boolean()) {
        if (value.get<bool>()) args.push_back("--" + key);
      } else if (value.is_array()) {
        for (const auto& v : value) add(v);
      } else {
        add(value);
      }
    }
    std::vector<const char*> cargv{argv[0]};
    for (const std::string& a : args) cargv.push_back(a.c_str());
    try {
      app.parse(static_cast<int>(cargv.size()), const_cast<char**>(cargv.data()));
    } catch (const CLI::ParseError& e) {
      std::cerr << "sparseplan-server: --config: " << e.what() << "\n";
      return 2;
    }
  }
  CLI11_PARSE(app, argc, argv);

  o.batcher.enabled = !no_batching;
  o.models.calibrate = !no_calibrate;
  o.log_requests = !quiet;
  o.sessions.idle_timeout = absl::Seconds(idle_timeout_s);
  o.batcher.max_chunk_seconds = max_chunk_ms * 1e-3;
  o.drain_grace = absl::Seconds(drain_grace_s);
  o.drain_delay = absl::Seconds(drain_delay_s);
  if (!http_port_file.empty() && o.http_listen.empty()) {
    std::cerr << "sparseplan-server: --http-port-file needs --http-listen\n";
    return 2;
  }
  if (!metrics_port_file.empty() && o.metrics_listen.empty()) {
    std::cerr << "sparseplan-server: --metrics-port-file needs --metrics-listen\n";
    return 2;
  }
  for (const std::string& k : api_keys) o.auth.planning_keys.insert(k);
  for (const std::string& k : admin_keys) o.auth.admin_keys.insert(k);
  for (auto [file, set] : {std::pair{&api_key_file, &o.auth.planning_keys}, std::pair{&admin_key_file, &o.auth.admin_keys}}) {
    if (file->empty()) continue;
    bool ok;
    for (const std::string& k : ReadKeyFile(*file, &ok)) set->insert(k);
    if (!ok) {
      std::cerr << "sparseplan-server: cannot read key file '" << *file << "'\n";
      return 2;
    }
  }

  if (pipe(g_signal_pipe) != 0) return 1;
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
  // glibc gives each thread that allocates its own arena (up to 8 per core); after a burst of a thousand
  // streams their free memory stays resident, fragmented over many arenas. Four arenas, trimmed every
  // second by the server's housekeeping, keep RSS flat across bursts (docs/BENCHMARKS.md, soak).
  mallopt(M_ARENA_MAX, 4);

  auto server = sparseplan::server::PlanningServer::Start(o);
  if (!server.ok()) {
    std::cerr << "sparseplan-server: " << server.status().message() << "\n";
    return server.status().code() == absl::StatusCode::kInvalidArgument ? 2 : 1;
  }
  const auto& srv = **server;
  std::fprintf(stderr, "sparseplan-server: serving on port %d (%s, batching %s, %d model(s))", srv.port(),
               o.tls.cert_file.empty() ? "plaintext" : "TLS", o.batcher.enabled ? "on" : "off",
               static_cast<int>((*server)->models().List().size()));
  if (srv.http_port() > 0) std::fprintf(stderr, ", JSON gateway on port %d", srv.http_port());
  if (srv.metrics_port() > 0) std::fprintf(stderr, ", metrics on port %d", srv.metrics_port());
  std::fprintf(stderr, "\n");
  // The gRPC port file goes last: once it exists, every listener is up.
  for (auto [file, port] :
       {std::pair{&http_port_file, srv.http_port()}, std::pair{&metrics_port_file, srv.metrics_port()},
        std::pair{&port_file, srv.port()}}) {
    if (!file->empty() && !WritePortFile(*file, port)) {
      std::cerr << "sparseplan-server: cannot write port file '" << *file << "'\n";
      return 1;
    }
  }
  char c;
  while (read(g_signal_pipe[0], &c, 1) < 0 && errno == EINTR) {
  }
  std::fprintf(stderr, "sparseplan-server: draining (delay %.1f s, grace %.1f s)\n", drain_delay_s,
               drain_grace_s);
  (*server)->Drain();
  (*server)->Wait();
  std::fprintf(stderr, "sparseplan-server: stopped\n");
  return 0;
}
