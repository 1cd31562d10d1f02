// ServerProcess: runs the real sparseplan-server binary on loopback for a test, with every listener on
// port 0, and reads back the ports it bound (from --port-file, --http-port-file, --metrics-port-file).
#ifndef SPARSEPLAN_TESTS_GATEWAY_SERVER_PROCESS_H_
#define SPARSEPLAN_TESTS_GATEWAY_SERVER_PROCESS_H_

#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace sparseplan::testing {

struct ServerProcessOptions {
  std::vector<std::string> args;  // extra flags, after the listener flags
  bool http = true;               // --http-listen 127.0.0.1:0
  bool metrics = true;            // --metrics-listen 127.0.0.1:0 (off: --metrics-listen "")
  bool via_config = false;        // pass the listener settings in a --config JSON file, not as flags
};

// Options with just these extra flags.
inline ServerProcessOptions WithArgs(std::vector<std::string> args) {
  ServerProcessOptions options;
  options.args = std::move(args);
  return options;
}

class ServerProcess {
 public:
  // Starts the binary and waits (up to 60 s) until every listener is up. The error quotes the
  // server's log when it exits or times out first.
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(const ServerProcessOptions& options);
  ~ServerProcess();  // SIGKILL if still running; removes the scratch folder

  int grpc_port() const { return grpc_port_; }
  int http_port() const { return http_port_; }
  int metrics_port() const { return metrics_port_; }
  std::string http_url(const std::string& path) const;
  std::string metrics_url(const std::string& path) const;
  // A scratch folder removed with the process (config files, certificates).
  const std::string& dir() const { return dir_; }

  void Signal(int signo);
  // Waits for exit; the exit status, or -1 when it did not exit within `timeout_s` (or was signalled).
  int WaitExit(double timeout_s);
  // The server's stderr so far.
  std::string Log() const;

 private:
  ServerProcess() = default;

  pid_t pid_ = -1;
  std::string dir_;
  int grpc_port_ = 0, http_port_ = 0, metrics_port_ = 0;
};

// Runs the binary to completion with `args` (for flag errors); returns its exit status and stderr.
int RunServerToExit(const std::vector<std::string>& args, std::string* log);

// A fresh scratch folder under the test temp dir.
std::string MakeScratchDir();

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_GATEWAY_SERVER_PROCESS_H_
