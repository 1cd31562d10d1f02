// sparseplan-server: the planning server. Flags override the JSON --config file; see --help
// (server/server_flags.h parses both). Exit status: 0 after a drain, 2 for a usage error, 1 when
// serving fails. Usage errors go to stderr as text; everything after parsing goes through the log
// (server/log.h: --log-level, --log-format).
#include <malloc.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/synchronization/mutex.h"
#include "cli/installed_data.h"
#include "cli/version.h"
#include "nlohmann/json.hpp"
#include "server/log.h"
#include "server/planning_server.h"
#include "server/server_flags.h"

namespace {

using sparseplan::server::Log;
using sparseplan::server::LogLevel;

constexpr int kUsageError = 2;
constexpr int kServingError = 1;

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

// Serves until SIGTERM or SIGINT, then drains. Returns the exit status.
int Run(const sparseplan::server::ServerFlags& flags) {
  const sparseplan::server::ServerOptions& o = flags.options;
  if (pipe(g_signal_pipe) != 0) return kServingError;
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
    Log(LogLevel::kError, std::string(server.status().message()));
    return server.status().code() == absl::StatusCode::kInvalidArgument ? kUsageError : kServingError;
  }
  const auto& srv = **server;
  const int models = static_cast<int>((*server)->models().List().size());
  std::string serving = absl::StrFormat("serving on port %d (%s, batching %s, %d model(s))", srv.port(),
                                        o.tls.cert_file.empty() ? "plaintext" : "TLS",
                                        o.batcher.enabled ? "on" : "off", models);
  nlohmann::json fields = {{"port", srv.port()}, {"tls", !o.tls.cert_file.empty()}, {"models", models}};
  if (srv.http_port() > 0) {
    absl::StrAppend(&serving, ", JSON gateway on port ", srv.http_port());
    fields["http_port"] = srv.http_port();
  }
  if (srv.metrics_port() > 0) {
    absl::StrAppend(&serving, ", metrics on port ", srv.metrics_port());
    fields["metrics_port"] = srv.metrics_port();
  }
  Log(LogLevel::kInfo, serving, fields);
  // The gRPC port file goes last: once it exists, every listener is up.
  for (auto [file, port] :
       {std::pair{&flags.http_port_file, srv.http_port()},
        std::pair{&flags.metrics_port_file, srv.metrics_port()}, std::pair{&flags.port_file, srv.port()}}) {
    if (!file->empty() && !WritePortFile(*file, port)) {
      Log(LogLevel::kError, absl::StrCat("cannot write port file '", *file, "'"));
      return kServingError;
    }
  }
  char c;
  while (read(g_signal_pipe[0], &c, 1) < 0 && errno == EINTR) {
  }
  Log(LogLevel::kInfo, "draining",
      {{"delay_s", absl::ToDoubleSeconds(o.drain_delay)}, {"grace_s", absl::ToDoubleSeconds(o.drain_grace)}});
  (*server)->Drain();
  (*server)->Wait();
  Log(LogLevel::kInfo, "stopped");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // Debian builds Abseil without NDEBUG, which turns on Mutex deadlock detection: every Lock then
  // updates a process-wide lock graph under a global mutex (measured: ~5% of the gRPC threads' time
  // under load). Tests keep it on; the binaries turn it off.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  sparseplan::server::ServerFlags defaults = sparseplan::server::DefaultServerFlags();
  // The embedded default model: the installed copy (<prefix>/share/sparseplan/models), else the source
  // tree's, whose path the build compiles in.
#ifdef SPARSEPLAN_MODELS_DIR
  defaults.options.models.default_model_dir =
      sparseplan::cli::InstalledDataPath("models/pointmaze", SPARSEPLAN_MODELS_DIR "/pointmaze");
#endif
  // sparseplan_build_info{version,revision}: what --version prints.
  defaults.options.build.version = std::string(sparseplan::cli::ProjectVersion());
  defaults.options.build.revision = std::string(sparseplan::cli::GitDescribe());
  auto command = sparseplan::server::ParseServerFlags(std::vector<std::string>(argv, argv + argc), defaults);
  if (!command.ok()) {
    std::cerr << "sparseplan-server: " << command.status().message()
              << "\nRun with --help for more information.\n";
    return kUsageError;
  }
  if (!command->help.empty()) {
    std::cout << command->help;
    return 0;
  }
  sparseplan::server::InitLogging(command->flags.log);
  return Run(command->flags);
}
