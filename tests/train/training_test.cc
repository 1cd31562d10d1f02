// A tiny end-to-end training run on a generated PointMaze dataset: the encoder's MAE loss and the
// predictor's loss (train and held-out) fall; an interrupted and resumed run gives bitwise the same bundle
// as an uninterrupted one; the CLS baseline trains; the validation report covers every drop ratio; bad
// datasets, caches and options give clear errors.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "sim/datagen.h"
#include "train/encoder_training.h"
#include "train/feature_cache.h"
#include "train/predictor_training.h"
#include "train/validation.h"

namespace sparseplan::train {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class TinyTraining : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(
        (fs::temp_directory_path() / ("sparseplan_train_test_" + std::to_string(::getpid()))).string());
    fs::create_directories(*root_);
    auto r = sim::RunDatagen(PointMazeData("data", 24, 40, 32, 3));
    ASSERT_TRUE(r.ok()) << r.status();

    EncoderTrainOptions e;
    e.data_dir = *root_ + "/data";
    e.out_dir = *root_ + "/encoder";
    e.encoder.image_size = 32;
    e.encoder.patch_size = 8;
    e.encoder.width = 16;
    e.encoder.depth = 2;
    e.encoder.heads = 2;
    e.encoder.mlp_width = 32;
    e.mae.decoder_width = 16;
    e.mae.decoder_depth = 1;
    e.mae.decoder_heads = 2;
    e.mae.decoder_mlp = 32;
    e.steps = 200;
    e.batch = 16;
    e.lr = 2e-3;
    e.warmup = 20;
    e.checkpoint_every = 100;
    auto summary = TrainEncoder(e);
    ASSERT_TRUE(summary.ok()) << summary.status();
    encoder_summary_ = new TrainSummary(*summary);
    ASSERT_TRUE(
        BuildFeatureCache({*root_ + "/data"}, *root_ + "/encoder", *root_ + "/cache.safetensors", 64).ok());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete encoder_summary_;
  }

  // A random-action PointMaze dataset in root_/folder.
  static sim::DatagenOptions PointMazeData(const std::string& folder, int episodes, int steps, int size,
                                           uint64_t seed) {
    sim::DatagenOptions d;
    d.env = "pointmaze";
    d.out_dir = *root_ + "/" + folder;
    d.episodes = episodes;
    d.steps = steps;
    d.image_size = size;
    d.seed = seed;
    d.threads = 2;
    return d;
  }

  static PredictorTrainOptions Predictor(const std::string& out, AttentionMode mode) {
    PredictorTrainOptions p;
    p.cache_path = *root_ + "/cache.safetensors";
    p.encoder_dir = *root_ + "/encoder";
    p.out_dir = *root_ + "/" + out;
    p.mode = mode;
    p.predictor.depth = 2;
    p.predictor.heads = 2;
    p.predictor.dim_head = 8;
    p.predictor.mlp_width = 32;
    p.steps = 200;
    p.batch = 16;
    p.lr = 2e-3;
    p.warmup = 20;
    p.eval_every = 50;
    p.checkpoint_every = 50;
    p.val_fraction = 0.2;
    return p;
  }

  static std::string* root_;
  static TrainSummary* encoder_summary_;
};
std::string* TinyTraining::root_ = nullptr;
TrainSummary* TinyTraining::encoder_summary_ = nullptr;

TEST_F(TinyTraining, EncoderLossFallsAndRunIsExportedForTheCache) {
  EXPECT_LT(encoder_summary_->last_loss, 0.7 * encoder_summary_->first_loss)
      << "first " << encoder_summary_->first_loss << " last " << encoder_summary_->last_loss;
  EXPECT_TRUE(fs::exists(*root_ + "/encoder/encoder.safetensors"));
  auto cache = LoadFeatureCache(*root_ + "/cache.safetensors");
  ASSERT_TRUE(cache.ok()) << cache.status();
  EXPECT_EQ(cache->visual.size(0), 24 * 40);
  EXPECT_EQ(cache->visual.size(1), 16);
  EXPECT_EQ(cache->visual.size(2), 16);
  EXPECT_TRUE(torch::isfinite(cache->visual).all().item<bool>());
}

TEST_F(TinyTraining, SeveralDatasetsCacheTogetherInOrder) {
  ASSERT_TRUE(sim::RunDatagen(PointMazeData("data-b", 5, 30, 32, 11)).ok());
  const std::string both = *root_ + "/cache-both.safetensors";
  ASSERT_TRUE(BuildFeatureCache({*root_ + "/data-b", *root_ + "/data"}, *root_ + "/encoder", both, 64).ok());
  const std::string alone = *root_ + "/cache-b.safetensors";
  ASSERT_TRUE(BuildFeatureCache({*root_ + "/data-b"}, *root_ + "/encoder", alone, 64).ok());
  auto merged = LoadFeatureCache(both);
  auto b = LoadFeatureCache(alone);
  auto a = LoadFeatureCache(*root_ + "/cache.safetensors");
  ASSERT_TRUE(merged.ok() && a.ok() && b.ok());
  // The second dataset's episodes follow the first's, row for row.
  ASSERT_EQ(merged->lengths.size(), 5u + 24u);
  EXPECT_EQ(merged->lengths[0], 30);
  EXPECT_EQ(merged->lengths[5], 40);
  ASSERT_EQ(merged->visual.size(0), 5 * 30 + 24 * 40);
  EXPECT_TRUE(torch::equal(merged->visual.slice(0, 0, 150), b->visual));
  EXPECT_TRUE(torch::equal(merged->visual.slice(0, 150), a->visual));
  EXPECT_TRUE(torch::equal(merged->actions.slice(0, 150), a->actions));
  EXPECT_TRUE(torch::equal(merged->proprio.slice(0, 0, 150), b->proprio));

  // Datasets of another frame size do not cache together, and the error names the one that differs.
  ASSERT_TRUE(sim::RunDatagen(PointMazeData("data-64", 2, 30, 64, 11)).ok());
  auto s = BuildFeatureCache({*root_ + "/data", *root_ + "/data-64"}, *root_ + "/encoder",
                             *root_ + "/cache-bad.safetensors", 64);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("data-64"));
  EXPECT_EQ(BuildFeatureCache({}, *root_ + "/encoder", *root_ + "/cache-none.safetensors", 64).code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(TinyTraining, GroupedPredictorLossFallsResumesDeterministicallyAndValidates) {
  auto full_run = TrainPredictor(Predictor("grouped", AttentionMode::kGrouped));
  ASSERT_TRUE(full_run.ok()) << full_run.status();
  EXPECT_LT(full_run->last_loss, 0.7 * full_run->first_loss)
      << "first " << full_run->first_loss << " last " << full_run->last_loss;
  EXPECT_LT(full_run->held_out_last, full_run->held_out_first);

  // The same run, interrupted at step 50 (checkpointed) and resumed.
  PredictorTrainOptions interrupted = Predictor("grouped-resumed", AttentionMode::kGrouped);
  interrupted.stop_after = 50;
  auto part = TrainPredictor(interrupted);
  ASSERT_TRUE(part.ok()) << part.status();
  EXPECT_EQ(part->end_step, 50);
  EXPECT_FALSE(fs::exists(interrupted.out_dir + "/bundle/model.json"));
  interrupted.stop_after = 0;
  auto rest = TrainPredictor(interrupted);
  ASSERT_TRUE(rest.ok()) << rest.status();
  EXPECT_EQ(rest->start_step, 50);
  EXPECT_EQ(ReadAll(interrupted.out_dir + "/bundle/weights.safetensors"),
            ReadAll(*root_ + "/grouped/bundle/weights.safetensors"))
      << "resumed weights differ from the uninterrupted run";

  // A changed setting never resumes into the old checkpoint.
  PredictorTrainOptions changed = interrupted;
  changed.lr = 1e-3;
  auto refused = TrainPredictor(changed);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("other settings"));

  auto cache = LoadFeatureCache(*root_ + "/cache.safetensors");
  ASSERT_TRUE(cache.ok());
  ValidationOptions v;
  v.windows = 64;
  v.batch = 32;
  v.val_fraction = 0.2;
  auto rows = ValidateBundle(*root_ + "/grouped/bundle", *cache, v);
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 10u);
  EXPECT_EQ((*rows)[0].kept, 16);
  EXPECT_EQ((*rows)[5].kept, 8);
  EXPECT_EQ((*rows)[9].kept, 2);
  for (const auto& r : *rows) {
    EXPECT_TRUE(std::isfinite(r.error) && r.error > 0) << r.drop_ratio;
    EXPECT_GT(r.copy, 0);
  }
}

TEST_F(TinyTraining, ClsBaselineTrainsOnOneTokenPerFrame) {
  auto run = TrainPredictor(Predictor("cls", AttentionMode::kCls));
  ASSERT_TRUE(run.ok()) << run.status();
  EXPECT_LT(run->last_loss, run->first_loss);
  const std::string model_json = ReadAll(*root_ + "/cls/bundle/model.json");
  EXPECT_THAT(model_json, HasSubstr("\"cls\""));
  auto cache = LoadFeatureCache(*root_ + "/cache.safetensors");
  ASSERT_TRUE(cache.ok());
  ValidationOptions v;
  v.windows = 32;
  v.val_fraction = 0.2;
  auto rows = ValidateBundle(*root_ + "/cls/bundle", *cache, v);
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 1u);
  EXPECT_EQ((*rows)[0].kept, 1);
}

TEST_F(TinyTraining, FramePositionalEmbeddingVariantTrains) {
  PredictorTrainOptions p = Predictor("frame", AttentionMode::kGrouped);
  p.predictor.pos_embedding = io::PosEmbedding::kFrame;
  auto run = TrainPredictor(p);
  ASSERT_TRUE(run.ok()) << run.status();
  EXPECT_LT(run->last_loss, 0.7 * run->first_loss);
  EXPECT_THAT(ReadAll(p.out_dir + "/bundle/model.json"), HasSubstr("\"frame\""));
}

TEST_F(TinyTraining, MultiStepRolloutLossTrainsAndKeepsItsCheckpointApart) {
  PredictorTrainOptions p = Predictor("rollout", AttentionMode::kGrouped);
  p.rollout = 3;
  auto run = TrainPredictor(p);
  ASSERT_TRUE(run.ok()) << run.status();
  EXPECT_LT(run->last_loss, 0.7 * run->first_loss);
  EXPECT_LT(run->held_out_last, run->held_out_first);
  EXPECT_THAT(ReadAll(p.out_dir + "/train.log"), HasSubstr("held-out 3-step rollout loss"));
  // The checkpoint records the rollout: the same folder with another rollout does not resume into it.
  p.rollout = 2;
  auto refused = TrainPredictor(p);
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(std::string(refused.status().message()), HasSubstr("other settings"));
  p.rollout = 0;
  auto bad = TrainPredictor(p);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("--rollout"));
}

TEST_F(TinyTraining, ContinuedTrainingStartsFromABundleOrACheckpointAlike) {
  PredictorTrainOptions source = Predictor("init-source", AttentionMode::kGrouped);
  source.steps = 60;
  ASSERT_TRUE(TrainPredictor(source).ok());
  // The finished run's checkpoint holds the weights its bundle exported: continuing from either is the
  // same run, bit for bit; from nothing it is another.
  auto continued = [&](const std::string& out, const std::string& init) {
    PredictorTrainOptions p = Predictor(out, AttentionMode::kGrouped);
    p.steps = 30;
    p.init_bundle = init;
    auto run = TrainPredictor(p);
    EXPECT_TRUE(run.ok()) << run.status();
    return ReadAll(p.out_dir + "/bundle/weights.safetensors");
  };
  const std::string from_bundle = continued("init-bundle", source.out_dir + "/bundle");
  const std::string from_checkpoint =
      continued("init-checkpoint", source.out_dir + "/checkpoint.safetensors");
  EXPECT_FALSE(from_bundle.empty());
  EXPECT_EQ(from_bundle, from_checkpoint);
  EXPECT_NE(from_bundle, continued("init-none", ""));
  PredictorTrainOptions missing = Predictor("init-missing", AttentionMode::kGrouped);
  missing.init_bundle = *root_ + "/no-such-run";
  EXPECT_FALSE(TrainPredictor(missing).ok());
}

TEST_F(TinyTraining, BadInputsGiveClearErrors) {
  PredictorTrainOptions p = Predictor("bad", AttentionMode::kGrouped);
  p.cache_path = *root_ + "/nope.safetensors";
  auto missing = TrainPredictor(p);
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("nope.safetensors"));

  p = Predictor("bad", AttentionMode::kGrouped);
  p.cache_path = *root_ + "/encoder/encoder.safetensors";  // a safetensors file, but not a cache
  auto not_cache = TrainPredictor(p);
  ASSERT_FALSE(not_cache.ok());
  EXPECT_THAT(std::string(not_cache.status().message()), HasSubstr("not a feature cache"));

  p = Predictor("bad", AttentionMode::kGrouped);
  p.batch = 0;
  p.predictor.heads = -1;
  auto bad = TrainPredictor(p);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("--batch"));
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("--heads"));

  EncoderTrainOptions e;
  e.data_dir = *root_ + "/no-such-dataset";
  e.out_dir = *root_ + "/enc-bad";
  auto no_data = TrainEncoder(e);
  ASSERT_FALSE(no_data.ok());
  EXPECT_THAT(std::string(no_data.status().message()), HasSubstr("no-such-dataset"));

  e.data_dir = *root_ + "/data";
  e.encoder.image_size = 30;  // not a multiple of the patch
  auto bad_arch = TrainEncoder(e);
  ASSERT_FALSE(bad_arch.ok());
  EXPECT_THAT(std::string(bad_arch.status().message()), HasSubstr("--image-size"));
}

}  // namespace
}  // namespace sparseplan::train
