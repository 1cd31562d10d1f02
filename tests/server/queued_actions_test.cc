// Real-time chunking over Planner.Stream on the real server: an observation's queued actions (what the
// robot executes before the reply can reach it) are the reply's first rows, and CEM plans the rest given
// them, so a different queue gives a different continuation.
#include <gtest/gtest.h>

#include "tests/server/request_builders.h"
#include "tests/support/server_process.h"

namespace sparseplan::testing {
namespace {

// Opens a deterministic session (full token set, fixed seed), observes at 0, then at 5 with `queued`
// (rows x kActionDim raw actions, none when empty) and returns the second reply's chunk. The free rows
// differ only where the prefix changes which candidates are elite: with 16 samples x 2 iterations one
// seed kept the same elites with and without a queue (identical tails), so the search is 32 x 3.
v1::ActionChunk ChunkAfter(v1::Planner::Stub& stub, const std::string& id, const v1::FloatArray& queued) {
  grpc::ClientContext context;
  SetTimeout(context, 30000);
  auto stream = stub.Stream(&context);
  v1::StreamRequest open;
  *open.mutable_open() = MakeOpenSession(id, /*samples=*/32, /*iterations=*/3, /*horizon=*/2);
  open.mutable_open()->mutable_settings()->set_selector("full");
  v1::StreamRequest later = MakeStreamObservation(kFrameskip, kFrameskip, 5);
  if (queued.shape_size() > 0) *later.mutable_observation()->mutable_queued_actions() = queued;
  v1::StreamResponse response;
  v1::ActionChunk chunk;
  for (const v1::StreamRequest& r : {open, MakeStreamObservation(0, 0, 0), later}) {
    EXPECT_TRUE(stream->Write(r));
    EXPECT_TRUE(stream->Read(&response));
  }
  EXPECT_TRUE(response.has_chunk());
  chunk = response.chunk().chunk();
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
  return chunk;
}

TEST(QueuedActionsTest, TheReplyBeginsWithTheQueuedActionsAndPlansTheRestGivenThem) {
  auto server = ServerProcess::Start({.args = {"--threads", "2", "--quiet"}});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::Planner::NewStub(Connect((*server)->address()));
  const v1::FloatArray a = MakeActions(4, 7), b = MakeActions(4, 8);
  const v1::ActionChunk with_a = ChunkAfter(*stub, "rtc-a", a), with_b = ChunkAfter(*stub, "rtc-b", b);
  const v1::ActionChunk again_a = ChunkAfter(*stub, "rtc-a2", a), none = ChunkAfter(*stub, "rtc-0", {});
  constexpr int kRows = 2 * kFrameskip, kQueued = 4;
  for (const v1::ActionChunk* c : {&with_a, &with_b, &none}) {
    EXPECT_EQ(c->start_timestep(), kFrameskip);
    ASSERT_EQ(c->actions().values_size(), kRows * kActionDim);
  }
  for (int i = 0; i < kQueued * kActionDim; ++i) {  // raw -> normalized -> raw
    EXPECT_NEAR(with_a.actions().values(i), a.values(i), 1e-5) << "value " << i;
    EXPECT_NEAR(with_b.actions().values(i), b.values(i), 1e-5) << "value " << i;
  }
  // The free rows follow from the queue: the same queue plans the same, another queue or none differently.
  auto tail = [&](const v1::ActionChunk& c) {
    return std::vector<float>(c.actions().values().begin() + kQueued * kActionDim,
                              c.actions().values().end());
  };
  EXPECT_EQ(tail(with_a), tail(again_a));
  EXPECT_NE(tail(with_a), tail(with_b));
  EXPECT_NE(tail(with_a), tail(none));
  EXPECT_EQ((*server)->Stop(), 0);
}

}  // namespace
}  // namespace sparseplan::testing
