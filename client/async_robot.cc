#include "client/async_robot.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace sparseplan::client {
namespace {

// Errors that another attempt cannot fix: the episode ends with them.
bool IsPermanent(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kNotFound:
    case absl::StatusCode::kAlreadyExists:
    case absl::StatusCode::kPermissionDenied:
    case absl::StatusCode::kUnauthenticated:
    case absl::StatusCode::kFailedPrecondition:
    case absl::StatusCode::kOutOfRange:
    case absl::StatusCode::kUnimplemented:
    case absl::StatusCode::kDataLoss:
      return true;
    default:
      return false;
  }
}

double Ms(absl::Duration d) { return absl::ToDoubleMilliseconds(d); }

}  // namespace

AsyncRobot::AsyncRobot(const AsyncRobotOptions& options, Clock& clock, ChunkTransport& transport,
                       RobotIo& robot, ProposalSource* proposals)
    : options_(options),
      clock_(clock),
      transport_(transport),
      robot_(robot),
      proposals_(proposals),
      history_(options.action_dim, options.image_encoding),
      rng_(options.seed) {}

absl::StatusOr<EpisodeReport> AsyncRobot::RunEpisode(const EpisodeSpec& spec) {
  if (absl::Status st = ValidateAsyncRobotOptions(options_); !st.ok()) return st;
  if (spec.max_steps < 0) return absl::InvalidArgumentError("max_steps: must be >= 0");
  spec_ = &spec;
  report_ = EpisodeReport();
  report_.session_id = spec.open.session_id();
  queue_.emplace(options_.action_dim, options_.aggregate);
  origin_.clear();
  history_.Clear();
  pending_.reset();
  last_sent_ = -1;
  started_ = false;
  must_go_armed_ = true;
  last_chunk_rows_ = 0;
  arrived_ = false;
  stop_cost_ = std::max(0.0, options_.stop_cost);
  backoff_ = options_.reconnect_initial_backoff;
  if (proposals_ != nullptr) proposals_->BeginEpisode(spec.open.goal());

  const absl::Duration start = clock_.Now();
  v1::OpenSession open = spec.open;
  open.set_chunk_size(options_.chunk_size);
  open.clear_history();
  transport_.Open(open);
  state_ = StreamState::kOpening;
  state_since_ = start;
  disconnected_since_ = start;  // healthy only once a chunk arrives

  absl::Duration next_tick = start;
  absl::Status failure;
  while (report_.steps < spec.max_steps && !(spec.stop != nullptr && spec.stop->load())) {
    const absl::Duration now = clock_.Now();
    const int64_t t = queue_->next_timestep();
    absl::StatusOr<RobotFrame> frame = robot_.Capture();
    if (!frame.ok()) {
      failure = frame.status();
      break;
    }
    history_.AddFrame(t, std::move(*frame), now);
    if (failure = HandleEvents(now); !failure.ok()) break;
    HandleProposals(now);
    CheckTimeouts(now);
    if (failure = MaybeReconnect(now); !failure.ok()) break;
    if (failure = MaybeSend(t, now); !failure.ok()) break;
    if (started_) {
      if (failure = Execute(t); !failure.ok()) break;
    }
    Prune(queue_->next_timestep());
    next_tick += options_.control_period;
    const absl::Duration after = clock_.Now();
    if (after > next_tick) {
      ++report_.tick_overruns;
      next_tick = after;  // no catching up in bursts: the next period starts now
    }
    clock_.SleepUntil(next_tick);
  }
  transport_.Close();
  spec_ = nullptr;
  if (!failure.ok()) return failure;
  report_.seconds = absl::ToDoubleSeconds(clock_.Now() - start);
  report_.stop_cost = stop_cost_;
  return report_;
}

absl::Status AsyncRobot::HandleEvents(absl::Duration now) {
  while (std::optional<TransportEvent> event = transport_.Poll()) {
    switch (event->kind) {
      case TransportEvent::Kind::kOpened: {
        if (state_ != StreamState::kOpening) break;
        const v1::SessionOpened& opened = event->opened;
        if (opened.action_dim() != options_.action_dim) {
          return absl::FailedPreconditionError(absl::StrCat("Planner.Stream: the model's action_dim is ",
                                                            opened.action_dim(), ", the robot's ",
                                                            options_.action_dim));
        }
        if (!history_.empty() && opened.proprio_dim() > 0 &&
            static_cast<int>(history_.latest_frame().proprio.size()) != opened.proprio_dim()) {
          return absl::FailedPreconditionError(absl::StrCat("Planner.Stream: the model's proprio_dim is ",
                                                            opened.proprio_dim(), ", the robot senses ",
                                                            history_.latest_frame().proprio.size()));
        }
        if (opened.num_hist() > 0) num_hist_ = opened.num_hist();
        if (opened.frameskip() > 0) frameskip_ = opened.frameskip();
        if (options_.stop_cost < 0 && std::isfinite(opened.stop_cost()) && opened.stop_cost() > 0) {
          stop_cost_ = opened.stop_cost();
        }
        if (!opened.session_id().empty()) report_.session_id = opened.session_id();
        if (report_.reconnect_attempts > 0) ++report_.reconnects;
        state_ = StreamState::kOpen;
        break;
      }
      case TransportEvent::Kind::kChunk:
        if (absl::Status st = HandleChunk(*event, now); !st.ok()) return st;
        break;
      case TransportEvent::Kind::kClosed:
        if (IsPermanent(event->status.code())) return event->status;
        StreamBroke(event->status, now);
        break;
    }
  }
  return absl::OkStatus();
}

absl::Status AsyncRobot::HandleChunk(const TransportEvent& event, absl::Duration now) {
  const v1::ActionChunkReply& reply = event.chunk;
  const v1::FloatArray& actions = reply.chunk().actions();
  const int A = options_.action_dim;
  if (actions.shape_size() != 2 || actions.shape(1) != A || actions.shape(0) < 0 ||
      actions.values_size() != actions.shape(0) * A) {
    return absl::InternalError(absl::StrCat("Planner.Stream: chunk.actions: not a (T, ", A, ") array"));
  }
  const int64_t start = reply.chunk().start_timestep();
  const int64_t rows = actions.shape(0);
  const MergeStats merged =
      queue_->Merge(start, std::span<const float>(actions.values().data(), actions.values_size()));
  for (int64_t ts = std::max(start, queue_->next_timestep()); ts < start + rows; ++ts) {
    origin_[ts] = reply.observation_timestep();
  }
  report_.actions_added += merged.added;
  report_.actions_merged += merged.merged;
  report_.actions_stale += merged.stale;
  ++report_.chunks_received;
  const absl::Duration arrived = event.received != absl::ZeroDuration() ? event.received : now;
  if (pending_ && !pending_->awaiting_proposals && pending_->timestep == reply.observation_timestep()) {
    report_.latency_ms.push_back(Ms(arrived - pending_->captured));
    report_.overhead_ms.push_back(report_.latency_ms.back() - reply.timings().total_ms());
    pending_.reset();
  }
  report_.server_total_ms.push_back(reply.timings().total_ms());
  report_.server_queue_ms.push_back(reply.timings().queue_ms());
  report_.server_imagine_ms.push_back(reply.timings().imagine_ms());
  report_.drop_ratios.push_back(reply.imagination().drop_ratio());
  report_.candidate_indices.push_back(reply.chunk().candidate_index());
  report_.observed_costs.push_back(reply.has_observed_cost() ? reply.observed_cost() : -1.0);
  if (!arrived_ && stop_cost_ > 0 && reply.has_observed_cost() && std::isfinite(reply.observed_cost()) &&
      reply.observed_cost() < stop_cost_) {
    arrived_ = true;
    report_.arrived_step = report_.steps;
  }
  last_chunk_rows_ = static_cast<int>(rows);
  started_ = true;
  must_go_armed_ = true;
  disconnected_since_ = absl::InfiniteDuration();
  backoff_ = options_.reconnect_initial_backoff;
  return absl::OkStatus();
}

void AsyncRobot::StreamBroke(const absl::Status& status, absl::Duration now) {
  state_ = StreamState::kClosed;
  pending_.reset();  // its answer, if any, is lost with the stream
  report_.last_error = status.ToString();
  std::uniform_real_distribution<double> jitter(0.8, 1.2);
  reconnect_at_ = now + backoff_ * jitter(rng_);
  backoff_ = std::min(backoff_ * 2, options_.reconnect_max_backoff);
  if (disconnected_since_ == absl::InfiniteDuration()) disconnected_since_ = now;
}

void AsyncRobot::HandleProposals(absl::Duration now) {
  if (proposals_ == nullptr) return;
  while (std::optional<ProposalResult> result = proposals_->Poll()) {
    if (!pending_ || !pending_->awaiting_proposals || result->id != pending_->proposal_id)
      continue;  // abandoned
    absl::Status st = result->candidates.status();
    const int length = options_.proposal_chunk_length > 0 ? options_.proposal_chunk_length : 25;
    if (st.ok()) st = CheckCandidates(*result->candidates, length, options_.action_dim, "proposals");
    if (st.ok()) {
      v1::FloatArray* c = pending_->observation.mutable_candidates();
      *c = std::move(*result->candidates);
      if (!options_.action_low.empty()) {
        for (int i = 0; i < c->values_size(); ++i) {
          const int a = i % options_.action_dim;
          c->set_values(i, std::clamp(c->values(i), options_.action_low[a], options_.action_high[a]));
        }
      }
    } else {
      // Without candidates the server plans by itself (CEM): a slower answer beats none.
      ++report_.proposals_failed;
      report_.last_proposal_error = st.ToString();
    }
    pending_->awaiting_proposals = false;
    pending_->sent = now;
    transport_.Send(std::move(pending_->observation));
  }
}

void AsyncRobot::CheckTimeouts(absl::Duration now) {
  if (state_ == StreamState::kOpening && now - state_since_ > options_.reply_timeout) {
    ++report_.reply_timeouts;
    StreamBroke(absl::DeadlineExceededError(absl::StrCat("Planner.Stream: the session did not open within ",
                                                         absl::FormatDuration(options_.reply_timeout))),
                now);
    return;
  }
  if (!pending_) return;
  if (pending_->awaiting_proposals) {
    if (now - pending_->captured > options_.reply_timeout) {
      ++report_.proposals_failed;
      report_.last_proposal_error = "proposals: no answer within the reply timeout";
      pending_.reset();  // the observation is abandoned; the next one is sent as usual
    }
    return;
  }
  if (state_ == StreamState::kOpen && now - pending_->sent > options_.reply_timeout) {
    ++report_.reply_timeouts;
    StreamBroke(absl::DeadlineExceededError(absl::StrCat(
                    "Planner.Stream: no chunk for the observation at timestep ", pending_->timestep,
                    " within ", absl::FormatDuration(options_.reply_timeout))),
                now);
  }
}

absl::Status AsyncRobot::MaybeReconnect(absl::Duration now) {
  if (disconnected_since_ != absl::InfiniteDuration() &&
      now - disconnected_since_ > options_.reconnect_timeout) {
    return absl::DeadlineExceededError(
        absl::StrCat("Planner.Stream: no chunk for ", absl::FormatDuration(now - disconnected_since_),
                     report_.last_error.empty() ? "" : "; last error: ", report_.last_error));
  }
  if (state_ != StreamState::kClosed || now < reconnect_at_) return absl::OkStatus();
  v1::OpenSession open = spec_->open;
  open.set_chunk_size(options_.chunk_size);
  open.clear_history();
  last_sent_ = -1;
  if (started_) {
    // The frame just captured ends the resent history; the next observation comes after it.
    const int64_t end = history_.latest_timestep();
    absl::StatusOr<v1::History> history = history_.ResumeHistory(end, num_hist_, frameskip_);
    if (!history.ok()) return history.status();
    *open.mutable_history() = std::move(*history);
    last_sent_ = end;
  }
  ++report_.reconnect_attempts;
  transport_.Open(open);
  state_ = StreamState::kOpening;
  state_since_ = now;
  return absl::OkStatus();
}

int AsyncRobot::EffectiveChunkSize() const {
  return options_.chunk_size > 0 ? options_.chunk_size : last_chunk_rows_;
}

absl::Status AsyncRobot::MaybeSend(int64_t t, absl::Duration now) {
  if (arrived_ || state_ != StreamState::kOpen || pending_ || t <= last_sent_) return absl::OkStatus();
  const bool must_go = queue_->empty() && must_go_armed_;
  const int chunk = EffectiveChunkSize();
  const bool below_threshold = chunk <= 0 || queue_->size() <= options_.chunk_size_threshold * chunk;
  if (!must_go && !below_threshold) return absl::OkStatus();
  if (!must_go && options_.align_to_frameskip && last_sent_ >= 0 && (t - last_sent_) % frameskip_ != 0) {
    return absl::OkStatus();
  }
  absl::StatusOr<v1::Observation> obs = history_.MakeObservation(t);
  if (!obs.ok()) return obs.status();
  v1::StreamObservation message;
  *message.mutable_observation() = std::move(*obs);
  if (last_sent_ >= 0 && t > last_sent_) {
    history_.ExecutedActions(last_sent_, t, message.mutable_executed_actions());
  }
  // The budget: how long the queue lasts, or for an empty queue what a normal observation would have (g x
  // chunk). Before the first chunk there is no queue to protect, but the robot gives up on a reply after
  // reply_timeout: the plan must come within that (a full default CEM on a slow machine may not, and
  // would then be refused by the server's work limit or abandoned on every retry).
  if (options_.latency_budget_fraction > 0) {
    double wait_ms = absl::ToDoubleMilliseconds(options_.reply_timeout);  // how long the robot can wait
    if (!queue_->empty() || chunk > 0) {
      const double lasts = queue_->empty() ? std::max(1.0, options_.chunk_size_threshold * chunk)
                                           : static_cast<double>(queue_->size());
      wait_ms = lasts * absl::ToDoubleMilliseconds(options_.control_period);
    }
    message.set_latency_budget_ms(std::clamp(wait_ms * options_.latency_budget_fraction, 1.0, 3.6e6));
  }
  if (options_.queued_actions && proposals_ == nullptr) AttachQueuedActions(t, chunk, &message);
  if (must_go) {
    must_go_armed_ = false;
    ++report_.must_go_sent;
  }
  ++report_.observations_sent;
  last_sent_ = t;
  pending_.emplace();
  pending_->timestep = t;
  pending_->captured = history_.frame(t).captured;
  pending_->sent = now;
  if (proposals_ == nullptr) {
    transport_.Send(std::move(message));
    return absl::OkStatus();
  }
  pending_->awaiting_proposals = true;
  pending_->proposal_id = next_proposal_id_++;
  ProposalRequest request;
  request.id = pending_->proposal_id;
  request.observation = message.observation();
  request.chunk_length = options_.proposal_chunk_length > 0 ? options_.proposal_chunk_length : 25;
  request.action_dim = options_.action_dim;
  pending_->observation = std::move(message);
  proposals_->Request(std::move(request));
  HandleProposals(now);  // inline sources answer at once
  return absl::OkStatus();
}

void AsyncRobot::AttachQueuedActions(int64_t t, int chunk, v1::StreamObservation* message) {
  int64_t rows = chunk > 1 ? chunk - 1 : 0;  // the server plans at least one row itself
  if (message->has_latency_budget_ms()) {
    const double periods = message->latency_budget_ms() / absl::ToDoubleMilliseconds(options_.control_period);
    rows = std::min<int64_t>(rows, static_cast<int64_t>(std::ceil(periods)));
  }
  const std::vector<float> head = queue_->Head(t, rows);
  if (head.empty()) return;
  const int64_t n = static_cast<int64_t>(head.size()) / options_.action_dim;
  v1::FloatArray* queued = message->mutable_queued_actions();
  queued->mutable_values()->Add(head.begin(), head.end());
  queued->add_shape(n);
  queued->add_shape(options_.action_dim);
  report_.queued_actions_sent += n;
}

absl::Status AsyncRobot::Execute(int64_t t) {
  std::optional<std::vector<float>> action = queue_->PopNext();
  ExecutedAction executed;
  executed.timestep = t;
  if (arrived_) {  // arrived: hold still (not an underrun)
    executed.held = true;
    executed.arrived = true;
    action =
        options_.safe_action.empty() ? std::vector<float>(options_.action_dim, 0.0f) : options_.safe_action;
  } else if (action) {
    auto it = origin_.find(t);
    if (it != origin_.end()) executed.chunk_observation = it->second;
  } else {
    ++report_.underruns;
    executed.held = true;
    action =
        options_.safe_action.empty() ? std::vector<float>(options_.action_dim, 0.0f) : options_.safe_action;
  }
  if (absl::Status st = robot_.Apply(*action); !st.ok()) return st;
  history_.AddExecuted(t, *action);
  ++report_.steps;
  if (spec_->on_execute) {
    executed.action = std::move(*action);
    spec_->on_execute(executed);
  }
  return absl::OkStatus();
}

void AsyncRobot::Prune(int64_t t) {
  const int64_t window = static_cast<int64_t>(num_hist_ - 1) * frameskip_;
  const int64_t keep_actions = std::min(last_sent_ >= 0 ? last_sent_ : t, t - window);
  history_.Prune(t - window, keep_actions);
  origin_.erase(origin_.begin(), origin_.lower_bound(t));
}

}  // namespace sparseplan::client
