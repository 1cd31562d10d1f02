// sparseplan-misbehave: a misbehaving client for the neighbours drill (loadtest/drills.py). At --rate
// calls per second in all, spread over --threads threads, it alternates two malformed calls:
//   - Planner.Rank with bytes that are no protobuf message (the server must answer INVALID_ARGUMENT);
//   - Planner.Stream whose first message opens nothing (INVALID_ARGUMENT; the stream then ends).
// It reports the calls it made, their codes and the CPU time it used, as one JSON line. It is C++ so that
// the drill measures what the malformed calls cost the server, not what a Python client's own CPU takes
// from the robots when every process shares one machine.
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <iostream>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/synchronization/mutex.h"
#include "cli/command_line.h"
#include "nlohmann/json.hpp"
#include "sparseplan/v1/planner.grpc.pb.h"

namespace {

using Clock = std::chrono::steady_clock;
namespace v1 = sparseplan::v1;

struct Flags {
  std::string target = "127.0.0.1:50051";
  double rate = 200;       // calls per second over all threads
  double duration_s = 10;  // 0: until SIGTERM / SIGINT
  int threads = 4;
  double timeout_s = 5;  // per call
};

struct Codes {
  std::mutex mu;
  std::map<int, int64_t> by_code;
  void Add(grpc::StatusCode c) {
    std::lock_guard<std::mutex> lock(mu);
    ++by_code[static_cast<int>(c)];
  }
};

std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop = true; }

// Rank with undecodable bytes, through the generic stub (the typed stub cannot send them).
grpc::StatusCode GarbageRank(grpc::GenericStub& generic, double timeout_s) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() +
                   std::chrono::microseconds(static_cast<int64_t>(timeout_s * 1e6)));
  const std::string bytes = "\xff\xfe garbage";
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1), reply;
  grpc::CompletionQueue cq;
  auto call = generic.PrepareUnaryCall(&ctx, "/sparseplan.v1.Planner/Rank", request, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&reply, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  cq.Next(&tag, &ok);
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
  return status.error_code();
}

// A Stream whose first message is empty (no OpenSession).
grpc::StatusCode UnopenedStream(v1::Planner::Stub& stub, double timeout_s) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() +
                   std::chrono::microseconds(static_cast<int64_t>(timeout_s * 1e6)));
  auto stream = stub.Stream(&ctx);
  stream->Write(v1::StreamRequest());
  stream->WritesDone();
  v1::StreamResponse response;
  while (stream->Read(&response)) {
  }
  return stream->Finish().error_code();
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

}  // namespace

int main(int argc, char** argv) {
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);  // as in sparseplan-loadgen
  Flags f;
  CLI::App app{
      "sparseplan-misbehave: malformed Rank and Stream calls at a steady rate (the neighbours drill)"};
  app.add_option("--target", f.target, "server host:port");
  app.add_option("--rate", f.rate, "malformed calls per second over all threads")
      ->check(CLI::Range(0.1, 1e5));
  app.add_option("--duration-s", f.duration_s, "seconds to run (0: until SIGTERM or SIGINT)")
      ->check(CLI::Range(0.0, 86400.0));
  app.add_option("--threads", f.threads, "client threads, each paced to rate / threads")
      ->check(CLI::Range(1, 256));
  app.add_option("--timeout-s", f.timeout_s, "deadline of each call")->check(CLI::Range(0.01, 600.0));
  if (auto exit_status = sparseplan::cli::ParseCommandLine(app, argc, argv, "sparseplan-misbehave"))
    return *exit_status;
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGINT, OnSignal);

  auto channel = grpc::CreateChannel(f.target, grpc::InsecureChannelCredentials());
  if (!channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10))) {
    std::cerr << "sparseplan-misbehave: cannot connect to " << f.target << "\n";
    return 1;
  }
  grpc::GenericStub generic(channel);
  auto stub = v1::Planner::NewStub(channel);
  Codes codes;
  std::atomic<int64_t> calls{0};
  const double cpu0 = CpuSeconds();
  const Clock::time_point start = Clock::now();
  const Clock::time_point end =
      f.duration_s > 0 ? start + std::chrono::microseconds(static_cast<int64_t>(f.duration_s * 1e6))
                       : Clock::time_point::max();
  // Each thread makes one Rank and one Stream per round: rounds every 2 * threads / rate seconds.
  const auto period = std::chrono::microseconds(static_cast<int64_t>(2.0 * f.threads / f.rate * 1e6));
  std::vector<std::thread> workers;
  for (int i = 0; i < f.threads; ++i) {
    workers.emplace_back([&] {
      Clock::time_point next = Clock::now();
      while (!g_stop && Clock::now() < end) {
        codes.Add(GarbageRank(generic, f.timeout_s));
        codes.Add(UnopenedStream(*stub, f.timeout_s));
        calls += 2;
        next += period;
        std::this_thread::sleep_until(next);
      }
    });
  }
  for (auto& w : workers) w.join();
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  nlohmann::json by_code;
  for (const auto& [code, n] : codes.by_code) by_code[std::to_string(code)] = n;
  nlohmann::json out = {{"calls", calls.load()},
                        {"seconds", seconds},
                        {"calls_per_s", calls.load() / std::max(seconds, 1e-9)},
                        {"codes", by_code},
                        {"cpu_s", CpuSeconds() - cpu0}};
  std::cout << out.dump() << std::endl;
  return 0;
}
