// Planner.Stream sessions across reconnects: a robot whose connection dies opens a new stream with the
// same session_id, resends its goal and recent history (OpenSession.history) and continues; the answers
// match a session that was never interrupted. A re-opened session never inherits the old one's state.
#include <gtest/gtest.h>

#include <cmath>

#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

using StreamPtr = std::unique_ptr<grpc::ClientReaderWriter<v1::StreamRequest, v1::StreamResponse>>;

// Full token set and a fixed seed: the answer depends only on goal, history and settings.
v1::OpenSession DeterministicOpen(const std::string& id) {
  v1::OpenSession open = MakeOpenSession(id, /*samples=*/16, /*iterations=*/2, /*horizon=*/2);
  open.mutable_settings()->set_selector("full");
  return open;
}

// The observation the robot sends at timestep t (executed actions since t - kFrameskip), with optional
// candidates to rank.
v1::StreamRequest ObservationAt(int64_t t, bool with_candidates) {
  v1::StreamRequest r = MakeStreamObservation(t, t == 0 ? 0 : kFrameskip, static_cast<int>(t));
  if (with_candidates) *r.mutable_observation()->mutable_candidates() = MakeCandidates(6, 2, 31);
  return r;
}

struct Session {
  std::unique_ptr<grpc::ClientContext> context;
  StreamPtr stream;
};

Session OpenStream(v1::Planner::Stub& stub, const v1::OpenSession& open, v1::SessionOpened* opened) {
  Session s;
  s.context = std::make_unique<grpc::ClientContext>();
  SetTimeout(*s.context, 30000);
  s.stream = stub.Stream(s.context.get());
  v1::StreamRequest request;
  *request.mutable_open() = open;
  EXPECT_TRUE(s.stream->Write(request));
  v1::StreamResponse response;
  EXPECT_TRUE(s.stream->Read(&response));
  EXPECT_TRUE(response.has_opened());
  if (opened != nullptr) *opened = response.opened();
  return s;
}

v1::ActionChunkReply Send(Session& s, const v1::StreamRequest& request) {
  EXPECT_TRUE(s.stream->Write(request));
  v1::StreamResponse response;
  EXPECT_TRUE(s.stream->Read(&response));
  EXPECT_TRUE(response.has_chunk());
  return response.chunk();
}

class StreamResumeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto server = ServerProcess::Start({.args = {"--threads", "2"}});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
  }
  void TearDown() override {
    if (server_) {
      EXPECT_EQ(server_->Stop(), 0);
    }
  }
  std::unique_ptr<ServerProcess> server_;
};

TEST_F(StreamResumeTest, ResumedSessionContinuesLikeAnUninterruptedOne) {
  // Reference: one stream from t = 0 to t = 15.
  std::vector<v1::ActionChunkReply> reference;
  {
    auto stub = v1::Planner::NewStub(Connect(server_->address()));
    Session s = OpenStream(*stub, DeterministicOpen("reference"), nullptr);
    for (int64_t t : {0, 5, 10, 15})
      reference.push_back(Send(s, ObservationAt(t, /*with_candidates=*/t == 15)));
    ASSERT_TRUE(s.stream->WritesDone());
    ASSERT_TRUE(s.stream->Finish().ok());
  }

  // The robot: observations 0, 5, 10 on one connection, which then dies.
  {
    auto stub = v1::Planner::NewStub(Connect(server_->address()));
    v1::SessionOpened opened;
    Session s = OpenStream(*stub, DeterministicOpen("robot-7"), &opened);
    EXPECT_EQ(opened.session_id(), "robot-7");
    for (int64_t t : {0, 5, 10}) {
      const v1::ActionChunkReply reply = Send(s, ObservationAt(t, false));
      EXPECT_EQ(reply.observation_timestep(), t);
      EXPECT_EQ(reply.chunk().start_timestep(), t);
    }
    s.context->TryCancel();
    v1::StreamResponse ignored;
    EXPECT_FALSE(s.stream->Read(&ignored));
    EXPECT_EQ(s.stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }

  // A new connection resumes: goal, the last num_hist observations and the actions executed between them.
  auto stub = v1::Planner::NewStub(Connect(server_->address()));
  v1::OpenSession resume = DeterministicOpen("robot-7");
  v1::History* history = resume.mutable_history();
  v1::FloatArray* executed = history->mutable_executed_actions();
  executed->add_shape(2 * kFrameskip);
  executed->add_shape(kActionDim);
  for (int64_t t : {0, 5, 10}) {
    const v1::StreamRequest sent = ObservationAt(t, false);
    *history->add_observations() = sent.observation().observation();
    for (float v : sent.observation().executed_actions().values()) executed->add_values(v);
  }
  v1::SessionOpened opened;
  Session s = OpenStream(*stub, resume, &opened);
  EXPECT_EQ(opened.session_id(), "robot-7");

  // t = 15 with candidates: the same window (frames 5, 10, 15) as the reference, so the same costs.
  const v1::ActionChunkReply resumed = Send(s, ObservationAt(15, /*with_candidates=*/true));
  const v1::ActionChunkReply& expected = reference[3];
  EXPECT_EQ(resumed.observation_timestep(), 15);
  EXPECT_EQ(resumed.chunk().start_timestep(), 15);
  EXPECT_EQ(resumed.chunk().candidate_index(), expected.chunk().candidate_index());
  EXPECT_NEAR(resumed.chunk().cost(), expected.chunk().cost(),
              1e-3 * std::max(1.0f, std::fabs(expected.chunk().cost())));
  ASSERT_EQ(resumed.chunk().actions().values_size(), expected.chunk().actions().values_size());
  for (int i = 0; i < expected.chunk().actions().values_size(); ++i) {
    EXPECT_EQ(resumed.chunk().actions().values(i), expected.chunk().actions().values(i));
  }

  // And it continues: t = 20 plans a chunk numbered from 20.
  const v1::ActionChunkReply next = Send(s, ObservationAt(20, false));
  EXPECT_EQ(next.observation_timestep(), 20);
  EXPECT_EQ(next.chunk().start_timestep(), 20);
  EXPECT_EQ(next.chunk().actions().shape(0), 2 * kFrameskip);

  // The resumed history is the session's: a timestep not after 20 is refused.
  EXPECT_TRUE(s.stream->Write(ObservationAt(20, false)));
  v1::StreamResponse response;
  EXPECT_FALSE(s.stream->Read(&response));
  const grpc::Status st = s.stream->Finish();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("observation.timestep"), std::string::npos) << st.error_message();
}

TEST_F(StreamResumeTest, ReopenWithoutHistoryInheritsNothing) {
  auto stub = v1::Planner::NewStub(Connect(server_->address()));
  {
    Session s = OpenStream(*stub, DeterministicOpen("robot-8"), nullptr);
    Send(s, ObservationAt(0, false));
    Send(s, ObservationAt(5, false));
    s.context->TryCancel();
    s.stream->Finish();
  }
  // Same id, no history: timestep 3 (before the old session's 5) is fine, the old frames are gone.
  Session s = OpenStream(*stub, DeterministicOpen("robot-8"), nullptr);
  const v1::ActionChunkReply reply = Send(s, MakeStreamObservation(3, 0, 3));
  EXPECT_EQ(reply.observation_timestep(), 3);
  ASSERT_TRUE(s.stream->WritesDone());
  EXPECT_TRUE(s.stream->Finish().ok());
  EXPECT_EQ(HealthCheck(Connect(server_->address())), "SERVING");
}

TEST_F(StreamResumeTest, ManyReconnectsKeepTimestepsConsistent) {
  // Every observation on a fresh connection that resends the last frames: each reply is numbered from
  // its observation, whatever replica state there was.
  auto stub = v1::Planner::NewStub(Connect(server_->address()));
  std::vector<v1::StreamRequest> sent;
  for (int64_t t = 0; t <= 25; t += kFrameskip) {
    v1::OpenSession open = DeterministicOpen("robot-9");
    const int first = std::max<int>(0, static_cast<int>(sent.size()) - kNumHist);
    v1::History* history = open.mutable_history();
    const int frames = static_cast<int>(sent.size()) - first;
    if (frames > 1) {
      history->mutable_executed_actions()->add_shape(static_cast<int64_t>(frames - 1) * kFrameskip);
      history->mutable_executed_actions()->add_shape(kActionDim);
    }
    for (int i = first; i < static_cast<int>(sent.size()); ++i) {
      *history->add_observations() = sent[i].observation().observation();
      if (i > first) {
        for (float v : sent[i].observation().executed_actions().values()) {
          history->mutable_executed_actions()->add_values(v);
        }
      }
    }
    Session s = OpenStream(*stub, open, nullptr);
    sent.push_back(ObservationAt(t, false));
    const v1::ActionChunkReply reply = Send(s, sent.back());
    EXPECT_EQ(reply.observation_timestep(), t);
    EXPECT_EQ(reply.chunk().start_timestep(), t);
    s.context->TryCancel();
    s.stream->Finish();
  }
}

TEST(StreamSessionsTest, EndedStreamsFreeTheirSessions) {
  // Room for two sessions: two open streams fill it, and ended streams leave no session behind.
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--max-sessions", "2"}});
  ASSERT_TRUE(server.ok()) << server.status();
  {
    auto stub = v1::Planner::NewStub(Connect((*server)->address()));
    Session a = OpenStream(*stub, DeterministicOpen("robot-a"), nullptr);
    Session b = OpenStream(*stub, DeterministicOpen("robot-b"), nullptr);
    {
      grpc::ClientContext context;
      SetTimeout(context, 10000);
      auto stream = stub->Stream(&context);
      v1::StreamRequest open;
      *open.mutable_open() = DeterministicOpen("robot-c");
      stream->Write(open);
      stream->WritesDone();
      v1::StreamResponse response;
      EXPECT_FALSE(stream->Read(&response));
      const grpc::Status st = stream->Finish();
      EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
      EXPECT_NE(st.error_message().find("sessions"), std::string::npos) << st.error_message();
    }
    a.stream->WritesDone();
    EXPECT_TRUE(a.stream->Finish().ok());
    b.context->TryCancel();  // a dropped connection frees its session too
    b.stream->Finish();
    for (int i = 0; i < 4; ++i) {
      Session s = OpenStream(*stub, DeterministicOpen("robot-" + std::to_string(i)), nullptr);
      Send(s, ObservationAt(0, false));
      s.stream->WritesDone();
      EXPECT_TRUE(s.stream->Finish().ok()) << "session " << i;
    }
  }
  EXPECT_EQ((*server)->Stop(), 0);
}

}  // namespace
}  // namespace sparseplan::testing
