// ServerProcess: runs the real sparseplan-server binary as a child process for integration tests.
//
// Start() forks and execs the binary with the given flags plus --port-file, captures its stderr in a
// file, and waits (bounded) until the port file holds the bound port. Stop() sends SIGTERM, waits a
// bounded time and falls back to SIGKILL. Every wait has a timeout, so a hung server fails the test
// instead of hanging it.
#ifndef SPARSEPLAN_TESTS_SERVER_SERVER_PROCESS_H_
#define SPARSEPLAN_TESTS_SERVER_SERVER_PROCESS_H_

#include <sys/types.h>

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace sparseplan::testing {

// The server binary under test: $SPARSEPLAN_SERVER_BINARY when set, else the path CMake compiled in
// ($<TARGET_FILE:sparseplan-server>).
const std::string& ServerBinary();

// True when `binary --help` mentions `flag` (cached per binary): lets the harness pass flags that only
// newer servers have.
bool ServerSupportsFlag(const std::string& flag, const std::string& binary = ServerBinary());

// A fresh temporary folder, removed recursively when the object dies.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

class ServerProcess {
 public:
  // Starts `binary` with `args` (the listen address defaults to 127.0.0.1:0 unless args has --listen,
  // and so does --metrics-listen where the binary has it) and waits up to `startup` for the port file. On failure the child is killed and the error carries
  // the tail of its stderr.
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(
      const std::vector<std::string>& args, std::chrono::milliseconds startup = std::chrono::seconds(30),
      const std::string& binary = ServerBinary());
  // Kills the child (SIGKILL) if it still runs.
  ~ServerProcess();

  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  pid_t pid() const { return pid_; }

  // Sends `signal` to the child.
  void Signal(int signal);
  // Waits up to `timeout` for the child to exit; its exit code (128 + signal when killed by one), or
  // nullopt on timeout. Idempotent once the child has exited.
  std::optional<int> WaitExit(std::chrono::milliseconds timeout);
  // SIGTERM, wait up to `grace`, then SIGKILL. Returns the exit code.
  int Stop(std::chrono::milliseconds grace = std::chrono::seconds(15));
  // Everything the child wrote to stderr so far.
  std::string Stderr() const;
  // stderr lines containing every one of `needles`.
  std::vector<std::string> LogLines(const std::vector<std::string>& needles) const;

 private:
  ServerProcess() = default;
  pid_t pid_ = -1;
  int port_ = 0;
  std::optional<int> exit_code_;
  std::unique_ptr<TempDir> dir_;
};

// Runs `binary` with `args` to completion (bounded by `timeout`; killed after it) and returns its exit
// code; its stderr goes to *stderr_text when given. For flag-validation checks that never serve.
absl::StatusOr<int> RunToExit(const std::vector<std::string>& args, std::chrono::milliseconds timeout,
                              std::string* stderr_text, const std::string& binary = ServerBinary());

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SERVER_SERVER_PROCESS_H_
