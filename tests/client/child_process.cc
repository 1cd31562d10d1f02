#include "tests/client/child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/str_cat.h"

namespace sparseplan::client::testing {
namespace {

using Clock = std::chrono::steady_clock;

std::string Binary(const char* env, const char* compiled) {
  if (const char* v = getenv(env); v != nullptr && *v) return v;
  return compiled;
}

}  // namespace

std::string ServerBinary() { return Binary("SPARSEPLAN_SERVER_BINARY", SPARSEPLAN_SERVER_BINARY); }
std::string RobotBinary() { return Binary("SPARSEPLAN_ROBOT_BINARY", SPARSEPLAN_ROBOT_BINARY); }
std::string CliBinary() { return Binary("SPARSEPLAN_CLI_BINARY", SPARSEPLAN_CLI_BINARY); }

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TempDir::TempDir() {
  std::string pattern = (std::filesystem::temp_directory_path() / "sparseplan-client-test-XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) std::abort();
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

absl::StatusOr<std::unique_ptr<ChildProcess>> ChildProcess::Start(const std::string& binary,
                                                                  const std::vector<std::string>& args,
                                                                  const std::string& log_dir,
                                                                  const std::string& name) {
  auto child = std::unique_ptr<ChildProcess>(new ChildProcess());
  child->stdout_path_ = log_dir + "/" + name + ".stdout";
  child->stderr_path_ = log_dir + "/" + name + ".stderr";
  std::vector<std::string> storage{binary};
  storage.insert(storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  // Opened before fork: the child of a threaded parent may only make async-signal-safe calls.
  const int out = open(child->stdout_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const int err = open(child->stderr_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const int in = open("/dev/null", O_RDONLY | O_CLOEXEC);
  if (out < 0 || err < 0 || in < 0) return absl::InternalError(absl::StrCat("open logs in ", log_dir));
  const pid_t pid = fork();
  if (pid < 0) return absl::InternalError(absl::StrCat("fork: ", std::strerror(errno)));
  if (pid == 0) {
    dup2(in, STDIN_FILENO);
    dup2(out, STDOUT_FILENO);
    dup2(err, STDERR_FILENO);
    execv(binary.c_str(), argv.data());
    _exit(127);
  }
  close(out);
  close(err);
  close(in);
  child->pid_ = pid;
  return child;
}

ChildProcess::~ChildProcess() {
  if (!exit_code_) {
    kill(pid_, SIGKILL);
    Wait(std::chrono::seconds(5));
  }
}

void ChildProcess::Signal(int signal) {
  if (!exit_code_) kill(pid_, signal);
}

std::optional<int> ChildProcess::Wait(std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  while (!exit_code_) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      break;
    }
    if (Clock::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return exit_code_;
}

std::string ChildProcess::Stdout() const { return ReadFile(stdout_path_); }
std::string ChildProcess::Stderr() const { return ReadFile(stderr_path_); }

absl::StatusOr<RunResult> RunToExit(const std::string& binary, const std::vector<std::string>& args,
                                    std::chrono::milliseconds timeout) {
  TempDir dir;
  const auto start = Clock::now();
  auto child = ChildProcess::Start(binary, args, dir.path(), "run");
  if (!child.ok()) return child.status();
  std::optional<int> code = (*child)->Wait(timeout);
  RunResult r;
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  r.out = (*child)->Stdout();
  r.err = (*child)->Stderr();
  if (!code) {
    return absl::DeadlineExceededError(
        absl::StrCat(binary, " still running after ", timeout.count(), " ms; stderr:\n", r.err));
  }
  r.exit_code = *code;
  return r;
}

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(
    const std::vector<std::string>& extra_args, int port) {
  auto s = std::make_unique<ServerProcess>();
  s->dir_ = std::make_unique<TempDir>();
  const std::string port_file = s->dir_->File("port");
  // No metrics listener: its default fixed port would collide between servers running in parallel.
  std::vector<std::string> args = {"--listen",
                                   absl::StrCat("127.0.0.1:", port),
                                   "--port-file",
                                   port_file,
                                   "--no-calibrate",
                                   "--metrics-listen",
                                   ""};
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  auto child = ChildProcess::Start(ServerBinary(), args, s->dir_->path(), "server");
  if (!child.ok()) return child.status();
  s->child_ = std::move(*child);
  const auto until = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < until) {
    const std::string text = ReadFile(port_file);
    if (!text.empty() && text.back() == '\n') {
      s->port_ = std::atoi(text.c_str());
      if (s->port_ > 0) return s;
    }
    if (auto code = s->child_->Wait(std::chrono::milliseconds(0))) {
      return absl::FailedPreconditionError(
          absl::StrCat("sparseplan-server exited with ", *code, " at startup:\n", s->child_->Stderr()));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return absl::DeadlineExceededError(
      absl::StrCat("sparseplan-server wrote no port file:\n", s->child_->Stderr()));
}

int ServerProcess::Stop() {
  child_->Signal(SIGTERM);
  if (auto code = child_->Wait(std::chrono::seconds(15))) return *code;
  child_->Signal(SIGKILL);
  return child_->Wait(std::chrono::seconds(5)).value_or(-1);
}

}  // namespace sparseplan::client::testing
