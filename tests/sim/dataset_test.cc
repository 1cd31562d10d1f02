// Dataset round trip (datagen -> reader), determinism, resume, and corrupted or truncated shards.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>

#include "nlohmann/json.hpp"
#include "sim/datagen.h"
#include "sim/dataset_format.h"
#include "sim/dataset_reader.h"
#include "sim/env_registry.h"
#include "sim/random.h"

namespace sparseplan::sim {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("sim_dataset_test_" + name);
  fs::remove_all(dir);
  return dir.string();
}

DatagenOptions Tiny(const std::string& dir) {
  DatagenOptions o;
  o.env = "pointmaze";
  o.out_dir = dir;
  o.episodes = 5;
  o.steps = 24;
  o.episodes_per_shard = 2;
  o.image_size = 32;
  o.seed = 42;
  o.threads = 2;
  return o;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteAll(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

TEST(DatasetTest, RoundTripMatchesAReplayOfTheEpisode) {
  const std::string dir = TempDir("roundtrip");
  absl::StatusOr<DatagenResult> result = RunDatagen(Tiny(dir));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->shards_written, 3);
  EXPECT_EQ(result->steps, 5 * 24);

  DatasetReaderOptions ro;
  ro.num_hist = 3;
  ro.frameskip = 5;
  absl::StatusOr<std::unique_ptr<DatasetReader>> reader = DatasetReader::Open(dir, ro);
  ASSERT_TRUE(reader.ok()) << reader.status();
  const DatasetInfo& info = (*reader)->info();
  EXPECT_EQ(info.env, "pointmaze");
  EXPECT_EQ(info.num_episodes, 5);
  ASSERT_EQ(info.action_std.size(), 2u);
  EXPECT_GT(info.action_std[0], 0.3);  // uniform in [-1, 1]: std ~0.58
  // Windows per episode: t + (3 + 1) * 5 <= 24 -> t in [0, 4].
  EXPECT_EQ((*reader)->num_windows(), 5 * 5);

  // Replay episode 3 in a fresh env with the recorded actions: frames and states must match exactly.
  Window w;
  int64_t found = -1;
  for (int64_t i = 0; i < (*reader)->num_windows(); ++i) {
    (*reader)->ReadWindow(i, &w);
    if (w.episode == 3 && w.start == 2) found = i;
  }
  ASSERT_GE(found, 0);
  (*reader)->ReadWindow(found, &w);
  EnvOptions eo;
  eo.image_size = 32;
  absl::StatusOr<std::unique_ptr<Env>> env = MakeEnv("pointmaze", eo);
  ASSERT_TRUE(env.ok());
  ASSERT_TRUE((*env)->Reset(MixSeed(42, 3)).ok());
  // Frame k of the window holds raw actions start + 5k .. start + 5k + 4. Replay from the recorded
  // state at the window start.
  ASSERT_TRUE((*env)->SetState(std::span<const double>(w.states.data(), 4)).ok());
  const size_t frame_bytes = 32 * 32 * 3;
  std::vector<uint8_t> frame(frame_bytes);
  for (int k = 0; k < 4; ++k) {
    ASSERT_TRUE((*env)->Render(frame).ok());
    int differing = 0;
    for (size_t i = 0; i < frame_bytes; ++i) differing += frame[i] != w.frames[k * frame_bytes + i];
    EXPECT_EQ(differing, 0) << "frame " << k;
    for (int j = 0; j < 5; ++j) {
      const double a[2] = {w.actions[(k * 5 + j) * 2], w.actions[(k * 5 + j) * 2 + 1]};
      ASSERT_TRUE((*env)->Step(a).ok());
    }
    if (k < 3) {
      // The env executed exactly the stored float32 actions, so the replay is bit-exact.
      const std::vector<double> s = (*env)->State();
      EXPECT_TRUE(std::equal(s.begin(), s.end(), w.states.begin() + (k + 1) * 4)) << "state " << k + 1;
    }
  }
}

TEST(DatasetTest, SameSeedSameBytesWhateverTheThreadCountAndResume) {
  const std::string a = TempDir("threads1"), b = TempDir("threads2");
  DatagenOptions oa = Tiny(a), ob = Tiny(b);
  oa.threads = 1;
  ob.threads = 2;
  ASSERT_TRUE(RunDatagen(oa).ok());
  ASSERT_TRUE(RunDatagen(ob).ok());
  for (const char* shard :
       {"shard-00000.safetensors", "shard-00001.safetensors", "shard-00002.safetensors"}) {
    EXPECT_EQ(ReadAll(a + "/" + shard), ReadAll(b + "/" + shard)) << shard;
  }
  EXPECT_EQ(ReadAll(a + "/dataset.json"), ReadAll(b + "/dataset.json"));

  // Resume: a deleted shard is regenerated identically, the others are reused.
  const std::string original = ReadAll(b + "/shard-00001.safetensors");
  fs::remove(b + "/shard-00001.safetensors");
  absl::StatusOr<DatagenResult> resumed = RunDatagen(ob);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_EQ(resumed->shards_written, 1);
  EXPECT_EQ(resumed->shards_reused, 2);
  EXPECT_EQ(ReadAll(b + "/shard-00001.safetensors"), original);

  // Other settings in the same folder are refused.
  ob.seed = 7;
  EXPECT_EQ(RunDatagen(ob).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(DatasetTest, CorruptedAndTruncatedShardsAreReportedByName) {
  const std::string dir = TempDir("corrupt");
  ASSERT_TRUE(RunDatagen(Tiny(dir)).ok());
  EXPECT_TRUE(VerifyDataset(dir).problems.empty());
  const std::string shard0 = dir + "/shard-00000.safetensors";
  const std::string shard1 = dir + "/shard-00001.safetensors";
  const std::string shard2 = dir + "/shard-00002.safetensors";
  const std::string bytes0 = ReadAll(shard0);

  // Truncated: the header promises more data than the file holds.
  WriteAll(shard0, bytes0.substr(0, bytes0.size() / 2));
  absl::StatusOr<std::unique_ptr<DatasetReader>> reader = DatasetReader::Open(dir, {});
  ASSERT_FALSE(reader.ok());
  EXPECT_NE(reader.status().message().find("shard-00000.safetensors"), std::string::npos) << reader.status();
  VerifyReport report = VerifyDataset(dir);
  ASSERT_EQ(report.problems.size(), 1u);
  EXPECT_NE(report.problems[0].find("shard-00000.safetensors"), std::string::npos);

  // A flipped byte in the frame data: only the checksum can tell, so --verify catches it.
  WriteAll(shard0, bytes0);
  std::string bytes1 = ReadAll(shard1);
  bytes1[bytes1.size() - 1000] ^= 0x5a;
  WriteAll(shard1, bytes1);
  report = VerifyDataset(dir);
  ASSERT_EQ(report.problems.size(), 1u);
  EXPECT_NE(report.problems[0].find("shard-00001.safetensors"), std::string::npos);
  EXPECT_NE(report.problems[0].find("checksum"), std::string::npos);

  // Garbage header, empty file, missing file: errors, never a crash.
  for (const std::string& junk :
       {std::string("\xff\xff\xff\xff\xff\xff\xff\x7f garbage", 17), std::string()}) {
    WriteAll(shard2, junk);
    report = VerifyDataset(dir);
    ASSERT_GE(report.problems.size(), 2u);
    EXPECT_NE(report.problems.back().find("shard-00002.safetensors"), std::string::npos)
        << report.problems.back();
  }
  fs::remove(shard2);
  reader = DatasetReader::Open(dir, {});
  ASSERT_FALSE(reader.ok());
  EXPECT_NE(reader.status().message().find("shard-00002.safetensors"), std::string::npos);

  // A broken dataset.json.
  WriteAll(dir + "/dataset.json", "{\"format\": 3");
  EXPECT_FALSE(DatasetReader::Open(dir, {}).ok());
  EXPECT_FALSE(VerifyDataset(dir).problems.empty());
}

TEST(DatasetTest, IncompleteDatasetIsRefused) {
  const std::string dir = TempDir("incomplete");
  ASSERT_TRUE(RunDatagen(Tiny(dir)).ok());
  absl::StatusOr<DatasetInfo> info = ReadDatasetInfo(dir);
  ASSERT_TRUE(info.ok());
  info->complete = false;
  ASSERT_TRUE(WriteDatasetInfo(dir, *info).ok());
  EXPECT_EQ(DatasetReader::Open(dir, {}).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(DatasetTest, ShuffledOrderIsADeterministicPermutation) {
  const std::string dir = TempDir("shuffle");
  ASSERT_TRUE(RunDatagen(Tiny(dir)).ok());
  DatasetReaderOptions ro;
  ro.num_hist = 1;
  ro.frameskip = 2;
  ro.seed = 9;
  absl::StatusOr<std::unique_ptr<DatasetReader>> a = DatasetReader::Open(dir, ro);
  absl::StatusOr<std::unique_ptr<DatasetReader>> b = DatasetReader::Open(dir, ro);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ((*a)->num_windows(), 5 * (24 - 4 + 1));
  const std::vector<int64_t> order = (*a)->ShuffledOrder(0);
  EXPECT_EQ(order, (*b)->ShuffledOrder(0));
  EXPECT_NE(order, (*a)->ShuffledOrder(1));
  EXPECT_EQ(std::set<int64_t>(order.begin(), order.end()).size(), order.size());

  // Actions are stacked per frame: frame k of the window holds raw actions start + 2k, start + 2k + 1.
  Window w0, w1;
  (*a)->ReadWindow(0, &w0);  // episode 0, start 0
  (*a)->ReadWindow(1, &w1);  // episode 0, start 1
  ASSERT_EQ(w0.actions.size(), 2u * 2 * 2);
  EXPECT_EQ(w0.start, 0);
  EXPECT_EQ(w1.start, 1);
  // Raw action 1 is frame 0's second action in w0 and frame 0's first action in w1.
  EXPECT_EQ(w0.actions[2], w1.actions[0]);
  EXPECT_EQ(w0.actions[3], w1.actions[1]);
}

// The expert's speed travels with its dataset; dataset.json files written before the field existed read as
// the only expert speed there was then (1.0), and as none for other policies.
TEST(DatasetTest, ExpertMaxStepRoundTripsAndDefaultsForOlderFiles) {
  DatasetInfo info;
  info.env = "pusht";
  info.policy = "expert";
  info.action_noise = 0.1;
  info.expert_max_step = 0.3;
  info.image_size = 64;
  info.action_dim = 2;
  info.state_dim = 7;
  info.proprio_dim = 4;
  info.episodes_per_shard = 1;
  absl::StatusOr<DatasetInfo> back = DatasetInfoFromJson(DatasetInfoToJson(info), "dataset.json");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->expert_max_step, 0.3);
  EXPECT_EQ(back->action_noise, 0.1);
  for (const char* policy : {"expert", "random"}) {
    info.policy = policy;
    nlohmann::json old = nlohmann::json::parse(DatasetInfoToJson(info));
    old.erase("expert_max_step");
    absl::StatusOr<DatasetInfo> read = DatasetInfoFromJson(old.dump(), "dataset.json");
    ASSERT_TRUE(read.ok()) << read.status();
    EXPECT_EQ(read->expert_max_step, std::string(policy) == "expert" ? 1.0 : 0.0) << policy;
  }
}

}  // namespace
}  // namespace sparseplan::sim
