// ProposalSource: where candidate action chunks come from in policy-guided planning. With no source the
// server optimizes chunks itself (CEM); with one, the robot sends K proposals with each observation and
// executes the chunk the world model ranks best. Sources: a local policy (sparseplan-robot's noisy
// scripted experts, standing in for a VLA) or a remote Proposer service (proposer.proto).
#ifndef SPARSEPLAN_CLIENT_PROPOSAL_SOURCE_H_
#define SPARSEPLAN_CLIENT_PROPOSAL_SOURCE_H_

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/synchronization/mutex.h"
#include "client/planner_client.h"
#include "sparseplan/proposer/v1/proposer.grpc.pb.h"
#include "sparseplan/v1/types.pb.h"

namespace sparseplan::client {

struct ProposalRequest {
  uint64_t id = 0;              // echoed in the result
  v1::Observation observation;  // as it will be sent (encoded image, proprio, timestep)
  int chunk_length = 0;         // raw actions per candidate (H * frameskip)
  int action_dim = 0;
};

struct ProposalResult {
  uint64_t id = 0;
  absl::StatusOr<v1::FloatArray> candidates;  // (K, chunk_length, action_dim) raw actions
};

// Used by one thread (the control loop); implementations may work on their own threads.
class ProposalSource {
 public:
  virtual ~ProposalSource() = default;
  // Called when an episode starts, with its goal.
  virtual void BeginEpisode(const v1::Goal& goal) { (void)goal; }
  // Starts proposing for `request`. Non-blocking for slow sources (they work on their own thread).
  virtual void Request(ProposalRequest request) = 0;
  // The oldest finished result, if any. Non-blocking.
  virtual std::optional<ProposalResult> Poll() = 0;
};

// Base of sources fast enough to run on the control thread (well under a control period per request):
// Request computes the result at once.
class InlineProposalSource : public ProposalSource {
 public:
  void Request(ProposalRequest request) final;
  std::optional<ProposalResult> Poll() final;

 protected:
  virtual absl::StatusOr<v1::FloatArray> Propose(const ProposalRequest& request) = 0;

 private:
  std::deque<ProposalResult> results_;
};

// Checks that `candidates` is (K >= 1, chunk_length, action_dim) with finite values; InvalidArgument
// naming `field` otherwise.
absl::Status CheckCandidates(const v1::FloatArray& candidates, int chunk_length, int action_dim,
                             absl::string_view field);

struct GrpcProposalOptions {
  PlannerClientOptions channel;                // target, TLS, API key, ... of the Proposer service
  int num_candidates = 8;                      // K asked for
  absl::Duration deadline = absl::Seconds(2);  // per Propose call
};

// Calls Proposer.Propose on a worker thread, one request at a time in order.
class GrpcProposalSource final : public ProposalSource {
 public:
  static absl::StatusOr<std::unique_ptr<GrpcProposalSource>> Create(const GrpcProposalOptions& options);
  ~GrpcProposalSource() override;

  void BeginEpisode(const v1::Goal& goal) override;
  void Request(ProposalRequest request) override;
  std::optional<ProposalResult> Poll() override;

 private:
  explicit GrpcProposalSource(const GrpcProposalOptions& options) : options_(options) {}
  void Work();

  GrpcProposalOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<proposer::v1::Proposer::Stub> stub_;
  std::thread worker_;

  absl::Mutex mu_;
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  v1::Goal goal_ ABSL_GUARDED_BY(mu_);
  std::deque<ProposalRequest> requests_ ABSL_GUARDED_BY(mu_);
  std::deque<ProposalResult> results_ ABSL_GUARDED_BY(mu_);
};

}  // namespace sparseplan::client

#endif  // SPARSEPLAN_CLIENT_PROPOSAL_SOURCE_H_
