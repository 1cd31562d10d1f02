#include "client/proposal_source.h"

#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace sparseplan::client {

void InlineProposalSource::Request(ProposalRequest request) {
  results_.push_back({request.id, Propose(request)});
}

std::optional<ProposalResult> InlineProposalSource::Poll() {
  if (results_.empty()) return std::nullopt;
  ProposalResult r = std::move(results_.front());
  results_.pop_front();
  return r;
}

absl::Status CheckCandidates(const v1::FloatArray& c, int chunk_length, int action_dim,
                             absl::string_view field) {
  if (c.shape_size() != 3 || c.shape(0) < 1 || c.shape(1) != chunk_length || c.shape(2) != action_dim) {
    std::string shape;
    for (int i = 0; i < c.shape_size(); ++i) absl::StrAppend(&shape, i ? ", " : "", c.shape(i));
    return absl::InvalidArgumentError(absl::StrCat(field, ".shape: (", shape, "), expected (K >= 1, ",
                                                   chunk_length, ", ", action_dim, ")"));
  }
  if (c.values_size() != c.shape(0) * c.shape(1) * c.shape(2)) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".values: ", c.values_size(), " values for shape (",
                                                   c.shape(0), ", ", c.shape(1), ", ", c.shape(2), ")"));
  }
  for (int i = 0; i < c.values_size(); ++i) {
    if (!std::isfinite(c.values(i)))
      return absl::InvalidArgumentError(absl::StrCat(field, ".values[", i, "]: not finite"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<GrpcProposalSource>> GrpcProposalSource::Create(
    const GrpcProposalOptions& options) {
  if (options.num_candidates < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("num_candidates: ", options.num_candidates, ", must be >= 1"));
  }
  if (options.deadline <= absl::ZeroDuration()) return absl::InvalidArgumentError("deadline: must be > 0");
  auto channel = MakeChannel(options.channel);
  if (!channel.ok()) return channel.status();
  auto source = std::unique_ptr<GrpcProposalSource>(new GrpcProposalSource(options));
  source->channel_ = std::move(*channel);
  source->stub_ = proposer::v1::Proposer::NewStub(source->channel_);
  source->worker_ = std::thread([s = source.get()] { s->Work(); });
  return source;
}

GrpcProposalSource::~GrpcProposalSource() {
  {
    absl::MutexLock lock(&mu_);
    stop_ = true;
  }
  worker_.join();
}

void GrpcProposalSource::BeginEpisode(const v1::Goal& goal) {
  absl::MutexLock lock(&mu_);
  goal_ = goal;
}

void GrpcProposalSource::Request(ProposalRequest request) {
  absl::MutexLock lock(&mu_);
  requests_.push_back(std::move(request));
}

std::optional<ProposalResult> GrpcProposalSource::Poll() {
  absl::MutexLock lock(&mu_);
  if (results_.empty()) return std::nullopt;
  ProposalResult r = std::move(results_.front());
  results_.pop_front();
  return r;
}

void GrpcProposalSource::Work() {
  for (;;) {
    ProposalRequest request;
    proposer::v1::ProposeRequest rpc;
    {
      absl::MutexLock lock(&mu_);
      mu_.Await(absl::Condition(
          +[](GrpcProposalSource* s)
               ABSL_EXCLUSIVE_LOCKS_REQUIRED(s->mu_) { return s->stop_ || !s->requests_.empty(); },
          this));
      if (stop_) return;
      request = std::move(requests_.front());
      requests_.pop_front();
      *rpc.mutable_goal() = goal_;
    }
    *rpc.mutable_observation() = std::move(request.observation);
    rpc.set_num_candidates(options_.num_candidates);
    rpc.set_chunk_length(request.chunk_length);
    rpc.set_action_dim(request.action_dim);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + absl::ToChronoMicroseconds(options_.deadline));
    if (!options_.channel.api_key.empty()) context.AddMetadata("x-api-key", options_.channel.api_key);
    proposer::v1::ProposeResponse response;
    ProposalResult result{request.id, absl::UnknownError("not answered")};
    absl::Status st = FromGrpcStatus(stub_->Propose(&context, rpc, &response), "Proposer.Propose");
    if (st.ok())
      st = CheckCandidates(response.candidates(), request.chunk_length, request.action_dim,
                           "Proposer.Propose: candidates");
    if (st.ok()) {
      result.candidates = std::move(*response.mutable_candidates());
    } else {
      result.candidates = st;
    }
    absl::MutexLock lock(&mu_);
    results_.push_back(std::move(result));
  }
}

}  // namespace sparseplan::client
