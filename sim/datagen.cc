#include "sim/datagen.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "sim/dataset_format.h"
#include "sim/dataset_reader.h"
#include "sim/dataset_writer.h"
#include "sim/env_registry.h"
#include "sim/policy.h"
#include "sim/random.h"

namespace sparseplan::sim {
namespace {

constexpr int64_t kTargetShardBytes = 256ll << 20;

// Settings that must match for a resumed run to continue a dataset.
bool SameSettings(const DatasetInfo& a, const DatasetInfo& b) {
  return a.env == b.env && a.variant == b.variant && a.policy == b.policy &&
         a.action_noise == b.action_noise && a.expert_max_step == b.expert_max_step &&
         a.image_size == b.image_size && a.num_episodes == b.num_episodes &&
         a.episode_length == b.episode_length && a.episodes_per_shard == b.episodes_per_shard &&
         a.frameskip == b.frameskip && a.seed == b.seed;
}

// Runs one episode and appends it to `out`.
absl::Status RecordEpisode(Env& env, Policy& policy, int64_t index, int64_t steps, uint64_t seed,
                           ShardContents* out) {
  const uint64_t episode_seed = MixSeed(seed, static_cast<uint64_t>(index));
  absl::StatusOr<Observation> obs = env.Reset(episode_seed);
  if (!obs.ok()) return obs.status();
  policy.Begin(env, MixSeed(episode_seed, 1));
  for (int64_t t = 0; t < steps; ++t) {
    out->frames.insert(out->frames.end(), obs->rgb.begin(), obs->rgb.end());
    const std::vector<double> state = env.State();
    out->states.insert(out->states.end(), state.begin(), state.end());
    out->proprio.insert(out->proprio.end(), obs->proprio.begin(), obs->proprio.end());
    std::vector<double> action = policy.Act(env);
    const ActionBounds bounds = env.action_bounds();
    for (size_t i = 0; i < action.size(); ++i) {
      // Execute exactly what is stored (float32), so replaying the dataset's actions is bit-exact.
      const float stored = static_cast<float>(std::clamp(action[i], bounds.low[i], bounds.high[i]));
      out->actions.push_back(stored);
      action[i] = stored;
    }
    obs = env.Step(action);
    if (!obs.ok())
      return absl::Status(obs.status().code(), absl::StrCat("episode ", index, ": ", obs.status().message()));
  }
  out->lengths.push_back(steps);
  out->episode_index.push_back(index);
  return absl::OkStatus();
}

void AccumulateStats(const io::TensorView& t, int dim, std::vector<double>* sum, std::vector<double>* sumsq) {
  const int64_t rows = t.NumElements() / dim;
  for (int64_t r = 0; r < rows; ++r) {
    for (int c = 0; c < dim; ++c) {
      float v;
      std::memcpy(&v, t.bytes.data() + (r * dim + c) * sizeof(float), sizeof(float));
      (*sum)[c] += v;
      (*sumsq)[c] += static_cast<double>(v) * v;
    }
  }
}

void FinishStats(int64_t n, const std::vector<double>& sum, const std::vector<double>& sumsq,
                 std::vector<double>* mean, std::vector<double>* std_out) {
  mean->assign(sum.size(), 0.0);
  std_out->assign(sum.size(), 1.0);
  if (n == 0) return;
  for (size_t c = 0; c < sum.size(); ++c) {
    (*mean)[c] = sum[c] / n;
    const double var = std::max(0.0, sumsq[c] / n - (*mean)[c] * (*mean)[c]);
    (*std_out)[c] = std::sqrt(var);
  }
}

}  // namespace

absl::StatusOr<DatagenResult> RunDatagen(const DatagenOptions& options) {
  if (options.out_dir.empty()) return absl::InvalidArgumentError("out_dir is required");
  if (options.episodes < 0 || options.steps <= 0) {
    return absl::InvalidArgumentError("episodes must be >= 0 and steps > 0");
  }
  EnvOptions env_options;
  env_options.image_size = options.image_size;
  env_options.variant = options.variant;
  env_options.assets_dir = options.assets_dir;
  // A probe env validates the settings and gives the sizes before any thread starts.
  absl::StatusOr<std::unique_ptr<Env>> probe = MakeEnv(options.env, env_options);
  if (!probe.ok()) return probe.status();
  if (absl::StatusOr<std::unique_ptr<Policy>> p =
          MakeDatasetPolicy(options.env, options.policy, options.expert);
      !p.ok()) {
    return p.status();
  }

  DatasetInfo info;
  info.env = options.env;
  info.variant = options.variant;
  info.policy = options.policy.empty() ? DefaultPolicyKind(options.env) : options.policy;
  info.action_noise = info.policy == "expert" ? options.expert.action_noise : 0.0;
  info.expert_max_step = info.policy == "expert" ? options.expert.max_step : 0.0;
  info.image_size = options.image_size;
  info.action_dim = (*probe)->action_dim();
  info.state_dim = (*probe)->state_dim();
  info.proprio_dim = (*probe)->proprio_dim();
  info.control_dt = (*probe)->control_dt();
  info.num_episodes = options.episodes;
  info.episode_length = options.steps;
  const int64_t episode_bytes = options.steps * options.image_size * options.image_size * 3;
  info.episodes_per_shard =
      options.episodes_per_shard > 0
          ? options.episodes_per_shard
          : std::max<int64_t>(1, kTargetShardBytes / std::max<int64_t>(1, episode_bytes));
  info.frameskip = options.frameskip;
  info.seed = options.seed;
  probe->reset();

  std::error_code ec;
  std::filesystem::create_directories(options.out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(options.out_dir, ": cannot create: ", ec.message()));
  if (std::filesystem::exists(options.out_dir + "/" + kDatasetJson)) {
    absl::StatusOr<DatasetInfo> existing = ReadDatasetInfo(options.out_dir);
    if (!existing.ok()) return existing.status();
    if (!SameSettings(*existing, info)) {
      return absl::FailedPreconditionError(
          absl::StrCat(options.out_dir, " holds a dataset made with other settings; use another folder"));
    }
  }
  if (absl::Status s = WriteDatasetInfo(options.out_dir, info); !s.ok()) return s;  // complete = false

  const int64_t num_shards = (options.episodes + info.episodes_per_shard - 1) / info.episodes_per_shard;
  const ShardLayout layout = LayoutOf(info);
  std::vector<ShardEntry> entries(num_shards);
  std::vector<int64_t> todo;
  DatagenResult result;
  int64_t done_episodes = 0;
  for (int64_t k = 0; k < num_shards; ++k) {
    const int64_t first = k * info.episodes_per_shard;
    const int64_t count = std::min(info.episodes_per_shard, options.episodes - first);
    entries[k] = {ShardFileName(k), count, count * options.steps};
    const std::string path = options.out_dir + "/" + entries[k].file;
    if (std::filesystem::exists(path)) {
      absl::StatusOr<ShardView> shard = OpenShard(path, layout, /*verify_data=*/true);
      if (shard.ok() && static_cast<int64_t>(shard->lengths.size()) == count &&
          shard->steps == count * options.steps && shard->episode_index.front() == first) {
        ++result.shards_reused;
        done_episodes += count;
        continue;
      }
    }
    todo.push_back(k);
  }
  if (options.progress) options.progress(done_episodes, options.episodes);

  const int threads = std::max<int>(
      1, std::min<int64_t>(options.threads > 0 ? options.threads : std::thread::hardware_concurrency(),
                           static_cast<int64_t>(todo.size())));
  std::atomic<size_t> next{0};
  std::mutex mu;
  absl::Status first_error;
  auto worker = [&] {
    absl::StatusOr<std::unique_ptr<Env>> env = MakeEnv(options.env, env_options);
    absl::StatusOr<std::unique_ptr<Policy>> policy =
        MakeDatasetPolicy(options.env, options.policy, options.expert);
    if (!env.ok() || !policy.ok()) {
      std::lock_guard<std::mutex> lock(mu);
      if (first_error.ok()) first_error = env.ok() ? policy.status() : env.status();
      return;
    }
    ShardContents contents;
    for (size_t i = next++; i < todo.size(); i = next++) {
      {
        std::lock_guard<std::mutex> lock(mu);
        if (!first_error.ok()) return;
      }
      const int64_t k = todo[i];
      contents = ShardContents{};
      contents.frames.reserve(entries[k].steps * options.image_size * options.image_size * 3);
      absl::Status status;
      for (int64_t e = 0; e < entries[k].episodes && status.ok(); ++e) {
        status = RecordEpisode(**env, **policy, k * info.episodes_per_shard + e, options.steps, options.seed,
                               &contents);
        if (status.ok() && options.progress) {
          std::lock_guard<std::mutex> lock(mu);
          options.progress(++done_episodes, options.episodes);
        }
      }
      if (status.ok()) status = WriteShard(options.out_dir + "/" + entries[k].file, k, layout, contents);
      std::lock_guard<std::mutex> lock(mu);
      if (!status.ok()) {
        if (first_error.ok()) first_error = status;
        return;
      }
      ++result.shards_written;
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads && !todo.empty(); ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  if (!first_error.ok()) return first_error;

  // Statistics over the whole dataset (reused shards included), for action/proprio normalization.
  std::vector<double> asum(info.action_dim), asq(info.action_dim), psum(info.proprio_dim),
      psq(info.proprio_dim);
  for (const ShardEntry& entry : entries) {
    absl::StatusOr<ShardView> shard = OpenShard(options.out_dir + "/" + entry.file, layout, false);
    if (!shard.ok()) return shard.status();
    AccumulateStats(*shard->actions, info.action_dim, &asum, &asq);
    AccumulateStats(*shard->proprio, info.proprio_dim, &psum, &psq);
    result.steps += shard->steps;
  }
  FinishStats(result.steps, asum, asq, &info.action_mean, &info.action_std);
  FinishStats(result.steps, psum, psq, &info.proprio_mean, &info.proprio_std);
  info.shards = entries;
  info.complete = true;
  if (absl::Status s = WriteDatasetInfo(options.out_dir, info); !s.ok()) return s;
  return result;
}

}  // namespace sparseplan::sim
