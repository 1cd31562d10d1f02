// Proposal sources: the remote Proposer (against an in-process fake service), candidate checks, and
// the local scripted experts that stand in for a VLA in sparseplan-robot.
#include "client/proposal_source.h"

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <thread>

#include "client/expert_proposals.h"
#include "sim/env_registry.h"
#include "sim/random.h"

namespace sparseplan::client {
namespace {

class FakeProposer final : public proposer::v1::Proposer::Service {
 public:
  bool malformed = false;
  grpc::Status Propose(grpc::ServerContext*, const proposer::v1::ProposeRequest* request,
                       proposer::v1::ProposeResponse* response) override {
    v1::FloatArray* c = response->mutable_candidates();
    c->add_shape(request->num_candidates());
    c->add_shape(malformed ? request->chunk_length() + 1 : request->chunk_length());
    c->add_shape(request->action_dim());
    const int n = c->shape(0) * c->shape(1) * c->shape(2);
    for (int i = 0; i < n; ++i) c->add_values(static_cast<float>(request->observation().timestep()));
    return grpc::Status::OK;
  }
};

std::optional<ProposalResult> WaitResult(ProposalSource& source) {
  for (int i = 0; i < 500; ++i) {
    if (auto r = source.Poll()) return r;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return std::nullopt;
}

TEST(GrpcProposalSourceTest, AsksTheProposerOffTheCallersThread) {
  FakeProposer service;
  int port = 0;
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  auto server = builder.BuildAndStart();
  GrpcProposalOptions o;
  o.channel.target = "127.0.0.1:" + std::to_string(port);
  o.num_candidates = 4;
  auto source = GrpcProposalSource::Create(o);
  ASSERT_TRUE(source.ok()) << source.status();
  ProposalRequest request;
  request.id = 7;
  request.observation.set_timestep(12);
  request.chunk_length = 10;
  request.action_dim = 2;
  (*source)->Request(request);
  auto result = WaitResult(**source);
  ASSERT_TRUE(result.has_value());
  EXPECT_EQ(result->id, 7u);
  ASSERT_TRUE(result->candidates.ok()) << result->candidates.status();
  EXPECT_EQ(result->candidates->shape(0), 4);
  EXPECT_EQ(result->candidates->values(0), 12.0f);

  service.malformed = true;
  request.id = 8;
  (*source)->Request(request);
  result = WaitResult(**source);
  ASSERT_TRUE(result.has_value());
  ASSERT_FALSE(result->candidates.ok());
  EXPECT_NE(result->candidates.status().message().find("shape"), std::string::npos);
  server->Shutdown();
}

TEST(CheckCandidatesTest, NamesTheProblem) {
  v1::FloatArray c;
  c.add_shape(2);
  c.add_shape(5);
  c.add_shape(2);
  for (int i = 0; i < 20; ++i) c.add_values(0.0f);
  EXPECT_TRUE(CheckCandidates(c, 5, 2, "proposals").ok());
  EXPECT_NE(CheckCandidates(c, 10, 2, "proposals").message().find("proposals.shape"), std::string::npos);
  c.set_values(3, std::nanf(""));
  EXPECT_NE(CheckCandidates(c, 5, 2, "proposals").message().find("proposals.values[3]"), std::string::npos);
}

struct Episode {
  std::unique_ptr<sim::Env> env;
  std::vector<double> goal;
};

Episode Start(const std::string& name, uint64_t seed) {
  sim::EnvOptions o;
  o.image_size = 64;
  o.render = false;
  auto env = sim::MakeEnv(name, o);
  EXPECT_TRUE(env.ok()) << env.status();
  EXPECT_TRUE((*env)->Reset(seed).ok());
  Episode e{std::move(*env), {}};
  e.goal = e.env->SampleGoalState(sim::MixSeed(seed, 0));
  return e;
}

// The noise-free controllers solve their tasks: they are sensible proposal policies.
class ControllerTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ControllerTest, SettlesAtEveryGoal) {
  const std::string name = GetParam();
  int successes = 0;
  const int episodes = 10;
  for (int seed = 0; seed < episodes; ++seed) {
    Episode e = Start(name, seed);
    auto controller = MakeGoalController(name, "", *e.env, e.goal, seed);
    ASSERT_TRUE(controller.ok()) << controller.status();
    // Success at the end, not on the way: the controller must settle at the goal.
    for (int t = 0; t < 150; ++t) ASSERT_TRUE(e.env->Step((*controller)->Act(*e.env)).ok());
    successes += e.env->IsSuccess(e.goal);
  }
  EXPECT_EQ(successes, episodes) << name;
}

INSTANTIATE_TEST_SUITE_P(Envs, ControllerTest, ::testing::Values("pointmaze", "wall"));

TEST(ExpertProposalSourceTest, ProposesKNoisyRolloutsInsideTheBoundsWithoutMovingTheRobot) {
  Episode e = Start("pointmaze", 3);
  sim::EnvOptions o;
  o.render = false;
  auto planning = sim::MakeEnv("pointmaze", o);
  ASSERT_TRUE(planning.ok());
  ExpertProposalOptions po;
  po.num_candidates = 5;
  po.noise = 0.3;
  auto source = ExpertProposalSource::Create(*e.env, std::move(*planning), "", po);
  ASSERT_TRUE(source.ok()) << source.status();
  ASSERT_TRUE((*source)->SetGoal(e.goal, 3).ok());
  const std::vector<double> before = e.env->State();
  ProposalRequest request;
  request.id = 1;
  request.observation.set_timestep(0);
  request.chunk_length = 25;
  request.action_dim = 2;
  (*source)->Request(request);
  auto result = (*source)->Poll();
  ASSERT_TRUE(result.has_value());
  ASSERT_TRUE(result->candidates.ok()) << result->candidates.status();
  const v1::FloatArray& c = *result->candidates;
  ASSERT_TRUE(CheckCandidates(c, 25, 2, "c").ok());
  EXPECT_EQ(c.shape(0), 5);
  for (float v : c.values()) {
    EXPECT_GE(v, -1.0f);
    EXPECT_LE(v, 1.0f);
  }
  // Different noise per candidate; the robot's env is untouched.
  EXPECT_NE(c.values(0), c.values(25 * 2));
  EXPECT_EQ(e.env->State(), before);
  // Deterministic for the same timestep.
  (*source)->Request(request);
  auto again = (*source)->Poll();
  ASSERT_TRUE(again->candidates.ok());
  EXPECT_EQ(again->candidates->SerializeAsString(), c.SerializeAsString());
}

}  // namespace
}  // namespace sparseplan::client
