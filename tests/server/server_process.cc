#include "tests/server/server_process.h"

#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <map>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"

namespace sparseplan::testing {
namespace {

using Clock = std::chrono::steady_clock;

std::string ReadWhole(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string Tail(const std::string& text, size_t n) { return text.size() <= n ? text : text.substr(text.size() - n); }

// fork + exec with stderr (and stdout) redirected to `log_path`. Returns the child's pid.
absl::StatusOr<pid_t> Spawn(const std::string& binary, const std::vector<std::string>& args,
                            const std::string& log_path) {
  std::vector<std::string> argv_storage{binary};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  // Opened before fork: only async-signal-safe calls may run in the child of a threaded parent.
  const int log_fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log_fd < 0) return absl::InternalError(absl::StrCat("open ", log_path, ": ", std::strerror(errno)));
  const pid_t pid = fork();
  if (pid < 0) {
    close(log_fd);
    return absl::InternalError(absl::StrCat("fork: ", std::strerror(errno)));
  }
  if (pid == 0) {
    dup2(log_fd, STDOUT_FILENO);
    dup2(log_fd, STDERR_FILENO);
    const int devnull = open("/dev/null", O_RDONLY);
    if (devnull >= 0) dup2(devnull, STDIN_FILENO);
    execv(binary.c_str(), argv.data());
    _exit(127);
  }
  close(log_fd);
  return pid;
}

// Non-blocking reap; exit code (128 + signal) once exited.
std::optional<int> TryReap(pid_t pid) {
  int status = 0;
  const pid_t r = waitpid(pid, &status, WNOHANG);
  if (r != pid) return std::nullopt;
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

std::optional<int> WaitFor(pid_t pid, std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  for (;;) {
    if (auto code = TryReap(pid)) return code;
    if (Clock::now() >= until) return std::nullopt;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

}  // namespace

bool ServerSupportsFlag(const std::string& flag, const std::string& binary) {
  static absl::Mutex mu;
  static std::map<std::string, std::string>* help = new std::map<std::string, std::string>();
  absl::MutexLock lock(&mu);
  auto it = help->find(binary);
  if (it == help->end()) {
    std::string text;
    (void)RunToExit({"--help"}, std::chrono::seconds(20), &text, binary);
    it = help->emplace(binary, text).first;
  }
  return it->second.find(flag) != std::string::npos;
}

namespace {

// Servers of parallel tests must not share the metrics endpoint's fixed default port (newer servers
// have one): unless the test chose, each gets a free port.
void AddMetricsDefault(const std::string& binary, std::vector<std::string>* args) {
  for (const std::string& a : *args) {
    if (a.rfind("--metrics-listen", 0) == 0 || a == "--help") return;
  }
  if (ServerSupportsFlag("--metrics-listen", binary)) args->insert(args->end(), {"--metrics-listen", "127.0.0.1:0"});
}

}  // namespace

const std::string& ServerBinary() {
  static const std::string path = [] {
    if (const char* env = getenv("SPARSEPLAN_SERVER_BINARY"); env != nullptr && *env) return std::string(env);
#ifdef SPARSEPLAN_SERVER_BINARY
    return std::string(SPARSEPLAN_SERVER_BINARY);
#else
    return std::string("sparseplan-server");
#endif
  }();
  return path;
}

TempDir::TempDir() {
  std::string pattern = (std::filesystem::temp_directory_path() / "sparseplan-test-XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) std::abort();
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(const std::vector<std::string>& args,
                                                                    std::chrono::milliseconds startup,
                                                                    const std::string& binary) {
  auto p = std::unique_ptr<ServerProcess>(new ServerProcess());
  p->dir_ = std::make_unique<TempDir>();
  const std::string port_file = p->dir_->File("port");
  std::vector<std::string> full = args;
  bool has_listen = false;
  for (const std::string& a : args) has_listen = has_listen || a == "--listen" || a.rfind("--listen=", 0) == 0;
  if (!has_listen) full.insert(full.end(), {"--listen", "127.0.0.1:0"});
  AddMetricsDefault(binary, &full);
  full.insert(full.end(), {"--port-file", port_file});
  auto pid = Spawn(binary, full, p->dir_->File("stderr.log"));
  if (!pid.ok()) return pid.status();
  p->pid_ = *pid;

  const auto until = Clock::now() + startup;
  while (Clock::now() < until) {
    // The server writes "<port>\n"; a partial write has no newline yet.
    const std::string text = ReadWhole(port_file);
    if (!text.empty() && text.back() == '\n') {
      p->port_ = std::atoi(text.c_str());
      if (p->port_ > 0) return p;
    }
    if (auto code = TryReap(p->pid_)) {
      p->exit_code_ = code;
      return absl::FailedPreconditionError(
          absl::StrCat("server exited with ", *code, " during startup; stderr:\n", Tail(p->Stderr(), 4000)));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const std::string log = p->Stderr();
  p->Signal(SIGKILL);
  p->WaitExit(std::chrono::seconds(5));
  return absl::DeadlineExceededError(absl::StrCat("server did not write its port file within ", startup.count(),
                                                  " ms; stderr:\n", Tail(log, 4000)));
}

ServerProcess::~ServerProcess() {
  if (pid_ > 0 && !exit_code_) {
    kill(pid_, SIGKILL);
    WaitExit(std::chrono::seconds(5));
  }
}

void ServerProcess::Signal(int signal) {
  if (pid_ > 0 && !exit_code_) kill(pid_, signal);
}

std::optional<int> ServerProcess::WaitExit(std::chrono::milliseconds timeout) {
  if (exit_code_) return exit_code_;
  exit_code_ = WaitFor(pid_, timeout);
  return exit_code_;
}

int ServerProcess::Stop(std::chrono::milliseconds grace) {
  if (exit_code_) return *exit_code_;
  Signal(SIGTERM);
  if (auto code = WaitExit(grace)) return *code;
  Signal(SIGKILL);
  auto code = WaitExit(std::chrono::seconds(5));
  return code.value_or(-1);
}

std::string ServerProcess::Stderr() const { return ReadWhole(dir_->File("stderr.log")); }

std::vector<std::string> ServerProcess::LogLines(const std::vector<std::string>& needles) const {
  std::vector<std::string> out;
  std::istringstream in(Stderr());
  std::string line;
  while (std::getline(in, line)) {
    bool all = true;
    for (const std::string& n : needles) all = all && line.find(n) != std::string::npos;
    if (all) out.push_back(line);
  }
  return out;
}

absl::StatusOr<int> RunToExit(const std::vector<std::string>& args, std::chrono::milliseconds timeout,
                              std::string* stderr_text, const std::string& binary) {
  TempDir dir;
  std::vector<std::string> full = args;
  AddMetricsDefault(binary, &full);
  auto pid = Spawn(binary, full, dir.File("stderr.log"));
  if (!pid.ok()) return pid.status();
  std::optional<int> code = WaitFor(*pid, timeout);
  if (!code) {
    kill(*pid, SIGKILL);
    WaitFor(*pid, std::chrono::seconds(5));
  }
  if (stderr_text != nullptr) *stderr_text = ReadWhole(dir.File("stderr.log"));
  if (!code) return absl::DeadlineExceededError(absl::StrCat("still running after ", timeout.count(), " ms"));
  return *code;
}

}  // namespace sparseplan::testing
