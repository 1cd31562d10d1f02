// ServerProcess: the real sparseplan-server binary as a child of the test (a ChildProcess), on loopback
// with every listener on port 0 unless the test picks the address. Start reads back the ports the server
// bound (--port-file, --http-port-file, --metrics-port-file); the server writes the gRPC port file last,
// once every listener is up, so Start returns a server that is ready for calls.
#ifndef SPARSEPLAN_TESTS_SUPPORT_SERVER_PROCESS_H_
#define SPARSEPLAN_TESTS_SUPPORT_SERVER_PROCESS_H_

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "tests/support/binaries.h"
#include "tests/support/child_process.h"
#include "tests/support/temp_dir.h"

namespace sparseplan::testing {

// What the harness passes besides `args`. Servers of tests running in parallel never share a port: every
// listener the harness opens is on port 0 (a free one) unless `listen` names another.
struct ServerOptions {
  // Further flags (TLS, keys, limits, --threads, --quiet, ...), after the harness's own. REQUIRES: none
  // of the flags the fields below set (the server refuses most flags given twice).
  std::vector<std::string> args = {};
  // --listen, the gRPC address. A fixed port restarts a server where a killed one was; "0.0.0.0:0"
  // needs --allow-insecure-remote or TLS in `args`.
  std::string listen = "127.0.0.1:0";
  bool http = false;       // --http-listen 127.0.0.1:0: the JSON gateway, on http_port()
  bool metrics = true;     // --metrics-listen 127.0.0.1:0, on metrics_port(); false: --metrics-listen ""
  bool calibrate = false;  // false: --no-calibrate (fast start); true: timing calibration at model load
  int threads = 0;         // --threads N when > 0; 0: the server's default
  // The listener settings and threads in a --config JSON file (threads as a JSON number) instead of
  // flags, to cover the config keys.
  bool via_config = false;
  std::chrono::milliseconds startup = std::chrono::seconds(60);  // how long Start waits for readiness
  std::string binary = ServerBinary();                           // the server binary to run
};

// One running server. Not thread-safe, except that the accessors of the ports and addresses (fixed at
// Start) may be read from any thread.
class ServerProcess {
 public:
  // Starts the server and waits up to options.startup until it is ready. When it exits or times out
  // first, it is killed and the error quotes the end of its log.
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(const ServerOptions& options);
  // SIGKILLs the server if it still runs; removes dir().
  ~ServerProcess() = default;

  int grpc_port() const { return grpc_port_; }
  int http_port() const { return http_port_; }        // 0 unless options.http
  int metrics_port() const { return metrics_port_; }  // 0 unless options.metrics
  // "127.0.0.1:<gRPC port>": the target for a channel (also when it listens on 0.0.0.0).
  std::string address() const { return "127.0.0.1:" + std::to_string(grpc_port_); }
  // "http://127.0.0.1:<port><path>" of the JSON gateway / the metrics endpoint; `path` starts with '/'.
  std::string http_url(const std::string& path) const;
  std::string metrics_url(const std::string& path) const;
  // The scratch folder of this server (port files, config, log), removed with the object.
  const std::string& dir() const { return dir_->path(); }

  // Sends `signal` to the server; nothing once it has exited.
  void Signal(int signal);
  // Waits up to `timeout` for the server to exit: its exit code (128 + signal when a signal killed
  // it), or nullopt while it still runs. Idempotent once it has exited.
  std::optional<int> WaitExit(std::chrono::milliseconds timeout);
  // SIGTERM, waits up to `grace`, then SIGKILL: the exit code (-1 when it would not exit).
  int Stop(std::chrono::milliseconds grace = std::chrono::seconds(15));
  // Everything the server wrote so far (stdout and stderr interleaved; its log lines are on stderr).
  std::string Log() const;
  // The lines of Log() that contain every one of `needles`.
  std::vector<std::string> LogLines(const std::vector<std::string>& needles) const;

 private:
  ServerProcess() = default;

  std::unique_ptr<TempDir> dir_;
  std::unique_ptr<ChildProcess> child_;  // declared after dir_: dies (killed) before its folder goes
  int grpc_port_ = 0, http_port_ = 0, metrics_port_ = 0;
};

// Runs the server binary with `args` to completion, for flag checks that never serve: its exit code,
// with its stdout and stderr in *log (when not null). Unless `args` sets --metrics-listen, adds
// --metrics-listen 127.0.0.1:0 (the default fixed port would collide between tests). DEADLINE_EXCEEDED when
// it still runs after `timeout`; it is then killed. Thread-safe.
absl::StatusOr<int> RunServerToExit(const std::vector<std::string>& args, std::string* log,
                                    std::chrono::milliseconds timeout = std::chrono::seconds(60));

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SUPPORT_SERVER_PROCESS_H_
