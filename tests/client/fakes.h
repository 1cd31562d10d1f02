// Test doubles for the async robot loop: a fake clock, a scripted planner transport, a fake robot and an
// inline proposal source. Everything runs on the test's thread; time moves only when the loop sleeps.
#ifndef SPARSEPLAN_TESTS_CLIENT_FAKES_H_
#define SPARSEPLAN_TESTS_CLIENT_FAKES_H_

#include <algorithm>
#include <functional>
#include <vector>

#include "client/chunk_transport.h"
#include "client/clock.h"
#include "client/proposal_source.h"
#include "client/robot_io.h"

namespace sparseplan::client::testing {

class FakeClock final : public Clock {
 public:
  absl::Duration Now() override { return now_; }
  void SleepUntil(absl::Duration t) override { now_ = std::max(now_, t); }
  void Advance(absl::Duration d) { now_ += d; }

 private:
  absl::Duration now_ = absl::Seconds(1000);
};

// A planner session scripted in fake time. By default it opens at once and answers each observation
// after reply_latency with a chunk of chunk_rows rows numbered from the observation's timestep whose
// action row i is {100 + observation timestep, i}, so tests can tell which chunk an action came from.
class FakeTransport final : public ChunkTransport {
 public:
  struct Sent {
    absl::Duration at;
    v1::StreamObservation observation;
  };

  explicit FakeTransport(FakeClock& clock) : clock_(clock) {}

  // Behaviour (set before the episode).
  absl::Duration open_latency = absl::ZeroDuration();
  absl::Duration reply_latency = absl::Milliseconds(20);
  int chunk_rows = 10;
  int num_hist = 3, frameskip = 5, action_dim = 2, proprio_dim = 2;
  float stop_cost = 0;  // SessionOpened.stop_cost (the model's arrival threshold)
  // Opens started in [refuse_opens_from, refuse_opens_until) fail (UNAVAILABLE) after open_latency.
  absl::Duration refuse_opens_from = absl::ZeroDuration();
  absl::Duration refuse_opens_until = absl::ZeroDuration();
  // When set, an Open is answered with this closing status (e.g. UNAUTHENTICATED).
  absl::Status open_error;
  // Observations whose timestep satisfies this get no answer at all.
  std::function<bool(int64_t)> unanswered = [](int64_t) { return false; };
  // Replaces the default answer.
  std::function<v1::ActionChunkReply(const v1::StreamObservation&)> answer;

  // Breaks the current stream at time `at` with `status` (answers not yet delivered are lost).
  void BreakAt(absl::Duration at, absl::Status status) { breaks_.push_back({at, std::move(status)}); }

  // What the robot did.
  std::vector<v1::OpenSession> opens;
  std::vector<Sent> sent;
  int closes = 0;

  void Open(const v1::OpenSession& open) override {
    opens.push_back(open);
    ++generation_;
    TransportEvent e;
    const absl::Duration due = clock_.Now() + open_latency;
    if (!open_error.ok()) {
      e.kind = TransportEvent::Kind::kClosed;
      e.status = open_error;
    } else if (clock_.Now() >= refuse_opens_from && clock_.Now() < refuse_opens_until) {
      e.kind = TransportEvent::Kind::kClosed;
      e.status = absl::UnavailableError("connection refused");
    } else {
      e.kind = TransportEvent::Kind::kOpened;
      e.opened.set_session_id(open.session_id());
      e.opened.set_num_hist(num_hist);
      e.opened.set_frameskip(frameskip);
      e.opened.set_action_dim(action_dim);
      e.opened.set_proprio_dim(proprio_dim);
      e.opened.set_stop_cost(stop_cost);
    }
    Schedule(due, std::move(e));
  }

  void Send(v1::StreamObservation observation) override {
    sent.push_back({clock_.Now(), observation});
    if (unanswered(observation.observation().timestep())) return;
    TransportEvent e;
    e.kind = TransportEvent::Kind::kChunk;
    e.chunk = answer ? answer(observation) : DefaultAnswer(observation);
    Schedule(clock_.Now() + reply_latency, std::move(e));
  }

  std::optional<TransportEvent> Poll() override {
    const absl::Duration now = clock_.Now();
    auto brk = breaks_.end();
    for (auto it = breaks_.begin(); it != breaks_.end(); ++it) {
      if (it->first <= now && (brk == breaks_.end() || it->first < brk->first)) brk = it;
    }
    // Events due before a break still arrive; those after it are lost with the stream.
    const absl::Duration limit = brk != breaks_.end() ? brk->first : now;
    auto best = queue_.end();
    for (auto it = queue_.begin(); it != queue_.end(); ++it) {
      if (it->generation != generation_ || it->due > limit) continue;
      if (best == queue_.end() || it->due < best->due) best = it;
    }
    if (best != queue_.end()) {
      TransportEvent e = std::move(best->event);
      e.received = best->due;
      queue_.erase(best);
      return e;
    }
    if (brk == breaks_.end()) return std::nullopt;
    TransportEvent closed;
    closed.kind = TransportEvent::Kind::kClosed;
    closed.status = brk->second;
    closed.received = brk->first;
    breaks_.erase(brk);
    queue_.clear();
    ++generation_;
    return closed;
  }

  void Close() override {
    ++closes;
    ++generation_;
    queue_.clear();
  }

  v1::ActionChunkReply DefaultAnswer(const v1::StreamObservation& o) const {
    v1::ActionChunkReply r;
    const int64_t t = o.observation().timestep();
    r.set_observation_timestep(t);
    v1::ActionChunk* c = r.mutable_chunk();
    c->set_start_timestep(t);
    c->set_candidate_index(o.has_candidates() ? 0 : -1);
    c->mutable_actions()->add_shape(chunk_rows);
    c->mutable_actions()->add_shape(action_dim);
    for (int i = 0; i < chunk_rows; ++i) {
      c->mutable_actions()->add_values(100.0f + static_cast<float>(t));
      for (int a = 1; a < action_dim; ++a) c->mutable_actions()->add_values(static_cast<float>(i));
    }
    r.mutable_timings()->set_total_ms(7.5);
    r.mutable_timings()->set_queue_ms(1.5);
    r.mutable_imagination()->set_drop_ratio(0.5f);
    return r;
  }

 private:
  struct Item {
    absl::Duration due;
    uint64_t generation;
    TransportEvent event;
  };
  void Schedule(absl::Duration due, TransportEvent e) { queue_.push_back({due, generation_, std::move(e)}); }

  FakeClock& clock_;
  uint64_t generation_ = 0;
  std::vector<Item> queue_;
  std::vector<std::pair<absl::Duration, absl::Status>> breaks_;
};

// A robot whose frame encodes how many actions it executed (proprio = {steps, 0}).
class FakeRobot final : public RobotIo {
 public:
  absl::StatusOr<RobotFrame> Capture() override {
    RobotFrame f;
    f.width = f.height = 4;
    f.rgb.assign(4 * 4 * 3, static_cast<uint8_t>(applied.size() % 256));
    f.proprio = {static_cast<float>(applied.size()), 0.0f};
    return f;
  }
  absl::Status Apply(std::span<const float> action) override {
    applied.emplace_back(action.begin(), action.end());
    return absl::OkStatus();
  }
  std::vector<std::vector<float>> applied;
};

// Proposes K candidates of constant value 0.5 (or fails when `fail` is set).
class FakeProposals final : public InlineProposalSource {
 public:
  int K = 3;
  bool fail = false;
  int requests = 0;

 protected:
  absl::StatusOr<v1::FloatArray> Propose(const ProposalRequest& r) override {
    ++requests;
    if (fail) return absl::UnavailableError("proposer down");
    v1::FloatArray c;
    c.add_shape(K);
    c.add_shape(r.chunk_length);
    c.add_shape(r.action_dim);
    for (int i = 0; i < K * r.chunk_length * r.action_dim; ++i) c.add_values(0.5f);
    return c;
  }
};

}  // namespace sparseplan::client::testing

#endif  // SPARSEPLAN_TESTS_CLIENT_FAKES_H_
