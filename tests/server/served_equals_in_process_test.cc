// The served MPC step is the in-process one: a Planner.Stream session on the real server and core's
// MpcPlanner, given the same model (the server's default bundle), frames, executed actions and settings,
// return bitwise-equal chunks and plan costs at every step: the same token subsets (a fresh random one
// per step), the same per-step CEM seeds, the same warm starts.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "core/model/embedders.h"
#include "core/model/world_model.h"
#include "core/ops/compute_pool.h"
#include "core/plan/mpc.h"
#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

constexpr uint64_t kSeed = 11;
constexpr int kHorizon = 3;

// The encoder tokens of one raw frame, encoded alone on one thread (as the server encodes an observation).
std::vector<float> EncodeAlone(const WorldModel& model, const v1::Image& image) {
  const v1::RawImage& raw = image.raw();
  ImageView view{reinterpret_cast<const uint8_t*>(raw.data().data()), raw.width(), raw.height(), 3, 0};
  ComputePool pool(1);
  EncoderOutput out;
  EXPECT_TRUE(model.encoder().Encode(std::span<const ImageView>(&view, 1), pool, &out).ok());
  const float* v = model.PredictorVisual(out, 0);
  return std::vector<float>(v, v + static_cast<size_t>(model.predictor_tokens()) * model.visual_width());
}

std::vector<float> Normalized(const io::VectorInputConfig& config,
                              const google::protobuf::RepeatedField<float>& raw) {
  std::vector<float> out(raw.size());
  NormalizeVectors(config, raw.data(), raw.size(), out.data());
  return out;
}

TEST(ServedEqualsInProcessTest, StreamStepsAreBitwiseTheMpcPlannersSteps) {
  auto model = WorldModel::Load(std::string(SPARSEPLAN_SOURCE_DIR) + "/models/pointmaze");
  ASSERT_TRUE(model.ok()) << model.status();
  const WorldModel& m = **model;
  const io::ModelConfig& c = m.config();
  ASSERT_EQ(c.frameskip, kFrameskip);
  auto server = ServerProcess::Start({.args = {"--threads", "2"}});
  ASSERT_TRUE(server.ok()) << server.status();

  // Served: random selector at 50% drop, warm starts, one planned step executed per observation.
  v1::OpenSession open = MakeOpenSession("equal", /*samples=*/24, /*iterations=*/3, kHorizon);
  *open.mutable_goal()->mutable_image() = RawImage(99);
  open.mutable_settings()->set_selector("random");
  open.mutable_settings()->set_drop_ratio(0.5f);
  open.mutable_settings()->mutable_cem()->set_warm_start(true);
  open.set_chunk_size(kFrameskip);
  auto stub = v1::Planner::NewStub(Connect((*server)->address()));
  grpc::ClientContext context;
  SetTimeout(context, 60000);
  auto stream = stub->Stream(&context);
  v1::StreamRequest request;
  *request.mutable_open() = open;
  ASSERT_TRUE(stream->Write(request));
  v1::StreamResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_opened()) << response.DebugString();

  // In process: the same settings through MpcPlanner.
  MpcOptions options;
  options.cem.horizon = kHorizon;
  options.cem.samples = 24;
  options.cem.topk = 6;
  options.cem.iterations = 3;
  options.cem.seed = kSeed;
  options.selector = SelectorKind::kRandom;
  options.selector_seed = kSeed;
  options.drop_ratio = 0.5f;
  options.warm_start = true;
  options.execute_steps = 1;
  auto planner = MpcPlanner::Create(m, options);
  ASSERT_TRUE(planner.ok()) << planner.status();
  ComputePool pool(1);
  RolloutScratch scratch;
  const std::vector<float> goal_visual = EncodeAlone(m, open.goal().image());
  const std::vector<float> goal_proprio = Normalized(c.proprio, open.goal().proprio());

  // The window the server keeps: the last num_hist frames and the actions between them.
  std::vector<std::vector<float>> visual, proprio, actions;  // per frame; actions after each frame
  for (int step = 0; step < 5; ++step) {
    const int64_t t = static_cast<int64_t>(step) * kFrameskip;
    v1::StreamRequest observation = MakeStreamObservation(t, step == 0 ? 0 : kFrameskip, 40 + step);
    ASSERT_TRUE(stream->Write(observation));
    ASSERT_TRUE(stream->Read(&response));
    ASSERT_TRUE(response.has_chunk()) << response.DebugString();
    const v1::ActionChunk& served = response.chunk().chunk();

    const v1::StreamObservation& o = observation.observation();
    if (step > 0) actions.push_back(Normalized(c.action, o.executed_actions().values()));
    visual.push_back(EncodeAlone(m, o.observation().image()));
    proprio.push_back(Normalized(c.proprio, o.observation().proprio()));
    while (static_cast<int>(visual.size()) > c.predictor.num_hist) {
      visual.erase(visual.begin());
      proprio.erase(proprio.begin());
      actions.erase(actions.begin());
    }
    std::vector<float> v, p, a;
    for (size_t f = 0; f < visual.size(); ++f) {
      v.insert(v.end(), visual[f].begin(), visual[f].end());
      p.insert(p.end(), proprio[f].begin(), proprio[f].end());
      if (f + 1 < visual.size()) a.insert(a.end(), actions[f].begin(), actions[f].end());
    }
    RolloutContext ctx;
    ctx.history_frames = static_cast<int>(visual.size());
    ctx.history_visual = v.data();
    ctx.history_proprio = p.data();
    ctx.history_actions = a.empty() ? nullptr : a.data();
    ctx.goal_visual = goal_visual.data();
    ctx.goal_proprio = goal_proprio.data();
    auto in_process = (*planner)->Step(ctx, {}, scratch, pool);
    ASSERT_TRUE(in_process.ok()) << in_process.status();

    SCOPED_TRACE("step " + std::to_string(step));
    EXPECT_EQ(response.chunk().imagination().tokens_kept(), in_process->subset.size());
    ASSERT_EQ(served.actions().values_size(), static_cast<int>(in_process->actions.size()));
    EXPECT_EQ(std::memcmp(served.actions().values().data(), in_process->actions.data(),
                          in_process->actions.size() * sizeof(float)),
              0);
    EXPECT_EQ(served.cost(), in_process->best_cost);  // bitwise: the same float
  }
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
  EXPECT_EQ((*server)->Stop(), 0);
}

}  // namespace
}  // namespace sparseplan::testing
