// Simulation benchmarks: physics steps/s (render off) and rendered frames/s per env at 64 and 224 px.
// Results and the command line are recorded in docs/sim/BENCHMARKS-sim.md.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "core/ops/rng.h"
#include "sim/env_registry.h"

namespace sparseplan::sim {
namespace {

std::unique_ptr<Env> MakeOrDie(const std::string& name, int size, bool render) {
  EnvOptions options;
  options.image_size = size;
  options.render = render;
  absl::StatusOr<std::unique_ptr<Env>> env = MakeEnv(name, options);
  if (!env.ok()) std::abort();
  return *std::move(env);
}

// One env step (frame_skip physics steps) with random actions, no rendering.
void BM_Step(benchmark::State& state, const std::string& name) {
  std::unique_ptr<Env> env = MakeOrDie(name, 64, false);
  (void)env->Reset(1);
  Rng rng(2);
  std::vector<double> action(env->action_dim());
  int64_t t = 0;
  for (auto _ : state) {
    for (double& a : action) a = rng.Uniform(-1, 1);
    if (!env->Step(action).ok() || ++t % 200 == 0) (void)env->Reset(t);
  }
  state.counters["env_steps/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
  state.counters["physics_steps/s"] = benchmark::Counter(
      state.iterations() * env->control_dt() / 0.01, benchmark::Counter::kIsRate);  // all scenes use dt 0.01
}

// One env step plus render + read-back of its frame. Wall time: llvmpipe rasterizes on its own threads.
void BM_Render(benchmark::State& state, const std::string& name) {
  const int size = static_cast<int>(state.range(0));
  std::unique_ptr<Env> env = MakeOrDie(name, size, false);
  (void)env->Reset(1);
  std::vector<uint8_t> frame(size * size * 3);
  std::vector<double> action(env->action_dim(), 0.3);
  (void)env->Render(frame);  // creates the GL context and uploads the model (~0.2-0.5 s): not measured
  for (auto _ : state) {
    // The state changes every frame (a step costs 10-60 us, small next to a frame; BM_Step measures it).
    (void)env->Step(action);
    (void)env->Render(frame);
    benchmark::DoNotOptimize(frame.data());
  }
  state.counters["frames/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}

void Register() {
  for (const std::string& name : EnvNames()) {
    benchmark::RegisterBenchmark(("BM_Step/" + name).c_str(), BM_Step, name)->UseRealTime();
    benchmark::RegisterBenchmark(("BM_Render/" + name).c_str(), BM_Render, name)
        ->Arg(64)
        ->Arg(224)
        ->UseRealTime();
  }
}

}  // namespace
}  // namespace sparseplan::sim

int main(int argc, char** argv) {
  sparseplan::sim::Register();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
