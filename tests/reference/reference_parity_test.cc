// Compares the engine end to end with the PyTorch reference (tests/reference/reference_model.py):
// encoder, predictor (both PE variants, full and half subsets, grouped masks, every window length),
// rollouts with their costs, a seeded CEM run and the RNG stream.
//
// The reference folder is produced by make_reference.py (a ctest fixture) and passed as argv[1]
// or SPARSEPLAN_REFERENCE_DIR.
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/io/safetensors.h"
#include "core/model/rollout.h"
#include "core/model/world_model.h"
#include "core/ops/rng.h"
#include "core/plan/cem.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

std::string g_reference_dir;

struct Cases {
  std::unique_ptr<io::SafetensorsFile> file;

  bool Has(const std::string& name) const { return file->Find(name) != nullptr; }
  std::vector<float> F(const std::string& name) const {
    auto v = file->ReadFloat(name);
    EXPECT_TRUE(v.ok()) << v.status();
    return v.ok() ? *v : std::vector<float>{};
  }
  std::vector<int64_t> Shape(const std::string& name) const {
    const io::TensorView* t = file->Find(name);
    EXPECT_NE(t, nullptr) << name;
    return t ? t->shape : std::vector<int64_t>{};
  }
  std::vector<int64_t> I64(const std::string& name) const {
    const io::TensorView* t = file->Find(name);
    EXPECT_NE(t, nullptr) << name;
    if (!t) return {};
    EXPECT_EQ(t->dtype, io::DType::kI64) << name;
    std::vector<int64_t> out(t->NumElements());
    std::memcpy(out.data(), t->bytes.data(), out.size() * sizeof(int64_t));
    return out;
  }
  std::vector<int32_t> I32(const std::string& name) const {
    std::vector<int64_t> v = I64(name);
    return std::vector<int32_t>(v.begin(), v.end());
  }
  std::string Meta(const std::string& key) const {
    auto it = file->metadata().find(key);
    return it == file->metadata().end() ? "" : it->second;
  }
};

// Max abs error <= 1e-4 * max(1, |ref|), element by element.
void ExpectClose(const std::vector<float>& got, const std::vector<float>& want, const std::string& what,
                 double tol = 1e-4) {
  ASSERT_EQ(got.size(), want.size()) << what;
  double worst = 0;
  size_t worst_i = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const double err =
        std::abs(static_cast<double>(got[i]) - want[i]) / std::max(1.0, std::abs(double(want[i])));
    if (!(err <= worst)) worst = err, worst_i = i;
  }
  EXPECT_LE(worst, tol) << what << ": worst relative error at " << worst_i << " got " << got[worst_i]
                        << " want " << want[worst_i];
}

class ReferenceParity : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(g_reference_dir.empty())
        << "pass the reference folder as argv[1] or SPARSEPLAN_REFERENCE_DIR";
    auto model = WorldModel::Load(g_reference_dir + "/bundle");
    ASSERT_TRUE(model.ok()) << model.status();
    model_ = std::move(*model);
    auto file = io::SafetensorsFile::Open(g_reference_dir + "/cases.safetensors");
    ASSERT_TRUE(file.ok()) << file.status();
    cases_.file = std::move(*file);
  }

  void CheckEncoder(const std::string& prefix, bool all_outputs) {
    const std::vector<int64_t> shape = cases_.Shape(prefix + ".frames");
    ASSERT_EQ(shape.size(), 4u);
    const io::TensorView* frames = cases_.file->Find(prefix + ".frames");
    const int n = static_cast<int>(shape[0]), h = static_cast<int>(shape[1]), w = static_cast<int>(shape[2]);
    std::vector<ImageView> views;
    for (int i = 0; i < n; ++i)
      views.push_back({frames->bytes.data() + static_cast<size_t>(i) * h * w * 3, h, w, 3, 0});
    EncoderOutput out;
    ASSERT_TRUE(model_->encoder().Encode(views, pool_, &out).ok());
    ExpectClose(out.patch_tokens, cases_.F(prefix + ".patch_tokens"), prefix + ".patch_tokens");
    if (all_outputs) {
      ExpectClose(out.cls, cases_.F(prefix + ".cls"), prefix + ".cls");
      ExpectClose(out.cls_attention, cases_.F(prefix + ".cls_attn"), prefix + ".cls_attn");
    }
  }

  void CheckPredictor(const std::string& prefix, bool grouped) {
    std::vector<float> tokens = cases_.F(prefix + ".input");
    const std::vector<int64_t> shape = cases_.Shape(prefix + ".input");
    const int B = static_cast<int>(shape[0]);
    std::vector<int32_t> indices, groups;
    if (grouped) {
      groups = cases_.I32(prefix + ".groups");
      for (int i = 0; i < model_->num_patches(); ++i) indices.push_back(i);
    } else {
      indices = cases_.I32(prefix + ".indices");
    }
    const int S = static_cast<int>(indices.size());
    const int F = static_cast<int>(shape[1] / S);
    std::vector<PredictorSample> samples;
    for (int b = 0; b < B; ++b) {
      samples.push_back(
          {static_cast<int64_t>(b) * F * S, F, S, indices.data(), grouped ? groups.data() : nullptr});
    }
    const int64_t rows = static_cast<int64_t>(B) * F * S;
    ASSERT_TRUE(model_->predictor().Validate(samples, rows).ok());
    PredictorScratch scratch;
    model_->predictor().Forward(samples, tokens.data(), rows, scratch, pool_);
    ExpectClose(tokens, cases_.F(prefix + ".output"), prefix);
  }

  // Reads the shared rollout context tensors under `prefix`.
  struct Context {
    std::vector<float> hist_visual, hist_proprio, hist_actions, goal_visual, goal_proprio;
    std::vector<int32_t> indices;
    int frames = 0;
    RolloutContext Get() const {
      RolloutContext c;
      c.history_frames = frames;
      c.history_visual = hist_visual.data();
      c.history_proprio = hist_proprio.data();
      c.history_actions = hist_actions.empty() ? nullptr : hist_actions.data();
      c.goal_visual = goal_visual.data();
      c.goal_proprio = goal_proprio.data();
      c.subset = indices;
      return c;
    }
  };
  Context ReadContext(const std::string& prefix) {
    Context c;
    c.hist_visual = cases_.F(prefix + ".hist_visual");
    c.hist_proprio = cases_.F(prefix + ".hist_proprio");
    c.hist_actions = cases_.F(prefix + ".hist_actions");
    c.goal_visual = cases_.F(prefix + ".goal_visual");
    c.goal_proprio = cases_.F(prefix + ".goal_proprio");
    c.indices = cases_.I32(prefix + ".indices");
    c.frames = static_cast<int>(cases_.Shape(prefix + ".hist_visual")[0]);
    return c;
  }

  ComputePool pool_{2};
  std::unique_ptr<WorldModel> model_;
  Cases cases_;
};

TEST_F(ReferenceParity, RngStreamMatches) {
  Rng rng(12345);
  const std::vector<int64_t> want = cases_.I64("rng.check");
  for (int64_t w : want) EXPECT_EQ(static_cast<int64_t>(rng.Next()), w);
  const io::TensorView* normals = cases_.file->Find("rng.normal");
  ASSERT_NE(normals, nullptr);
  std::vector<double> want_normal(normals->NumElements());
  std::memcpy(want_normal.data(), normals->bytes.data(), want_normal.size() * sizeof(double));
  Rng rng2(12345);
  for (double w : want_normal) EXPECT_DOUBLE_EQ(rng2.Normal(), w);
}

TEST_F(ReferenceParity, EncoderMatches) { CheckEncoder("enc", /*all_outputs=*/true); }

TEST_F(ReferenceParity, EncoderWithResizeMatches) { CheckEncoder("enc_resize", /*all_outputs=*/false); }

TEST_F(ReferenceParity, PredictorMatchesEveryWindowAndSubset) {
  for (int f = 1; f <= model_->config().predictor.num_hist; ++f) {
    for (const char* subset : {"full", "half"}) {
      SCOPED_TRACE(testing::Message() << "frames " << f << " subset " << subset);
      CheckPredictor("pred.f" + std::to_string(f) + "." + subset, /*grouped=*/false);
    }
  }
}

TEST_F(ReferenceParity, PredictorMatchesGroupedMask) {
  for (int f = 1; f <= model_->config().predictor.num_hist; ++f) {
    SCOPED_TRACE(testing::Message() << "frames " << f);
    CheckPredictor("pred.f" + std::to_string(f) + ".grouped", /*grouped=*/true);
  }
}

TEST_F(ReferenceParity, RolloutCostsMatch) {
  for (const char* name : {"f0_1_full", "f0_1_half", "f0_hist_full", "f0_hist_half"}) {
    SCOPED_TRACE(name);
    const std::string prefix = std::string("roll.") + name;
    Context ctx = ReadContext(prefix);
    const std::vector<float> candidates = cases_.F(prefix + ".candidates");
    const std::vector<int64_t> cshape = cases_.Shape(prefix + ".candidates");
    const int K = static_cast<int>(cshape[0]), H = static_cast<int>(cshape[1]);
    std::vector<float> costs(K),
        final_tokens(static_cast<size_t>(K) * ctx.indices.size() * model_->token_width());
    RolloutProblem problem{ctx.Get(), K, H, candidates.data(), costs.data(), final_tokens.data()};
    ASSERT_TRUE(ValidateRolloutProblem(*model_, problem).ok());
    RolloutScratch scratch;
    RolloutStats stats;
    RunRollouts(*model_, std::span<const RolloutProblem>(&problem, 1), scratch, pool_, &stats);
    EXPECT_EQ(stats.predictor_calls, H);
    ExpectClose(costs, cases_.F(prefix + ".costs"), prefix + ".costs");
    ExpectClose(final_tokens, cases_.F(prefix + ".final"), prefix + ".final");
  }
}

TEST_F(ReferenceParity, CemStepMatches) {
  Context ctx = ReadContext("cem");
  CemOptions options;
  options.horizon = std::stoi(cases_.Meta("cem.horizon"));
  options.samples = std::stoi(cases_.Meta("cem.samples"));
  options.topk = std::stoi(cases_.Meta("cem.topk"));
  options.iterations = std::stoi(cases_.Meta("cem.iterations"));
  options.init_sigma = std::stof(cases_.Meta("cem.init_sigma"));
  options.seed = std::stoull(cases_.Meta("cem.seed"));
  // The reference stores bounds per raw action dim; the engine tiles them over frameskip.
  auto tiled = [&](const std::vector<float>& per_dim) {
    std::vector<float> out(model_->step_action_dim());
    for (size_t d = 0; d < out.size(); ++d) out[d] = per_dim[d % per_dim.size()];
    return out;
  };
  ExpectClose(model_->normalized_action_low(), tiled(cases_.F("cem.lo")), "cem.lo");
  ExpectClose(model_->normalized_action_high(), tiled(cases_.F("cem.hi")), "cem.hi");
  RolloutScratch scratch;
  auto result = CemPlan(*model_, ctx.Get(), options, scratch, pool_);
  ASSERT_TRUE(result.ok()) << result.status();
  std::vector<float> iter_costs;
  for (const auto& c : result->iteration_costs) iter_costs.insert(iter_costs.end(), c.begin(), c.end());
  ExpectClose(iter_costs, cases_.F("cem.iter_costs"), "cem.iter_costs");
  ExpectClose(result->mean, cases_.F("cem.mean"), "cem.mean");
  ExpectClose(result->sigma, cases_.F("cem.sigma"), "cem.sigma");
}

}  // namespace
}  // namespace sparseplan

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  if (argc > 1) {
    sparseplan::g_reference_dir = argv[1];
  } else if (const char* env = std::getenv("SPARSEPLAN_REFERENCE_DIR")) {
    sparseplan::g_reference_dir = env;
  }
  return RUN_ALL_TESTS();
}
