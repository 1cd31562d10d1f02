// PlannerCore's Stream sessions: Open (a new or resumed session) and Observe (one observation in, one
// action chunk out). Imagination and admission are in imagination.cc, the one-shot calls in
// planner_one_shot.cc.
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/model/embedders.h"
#include "core/model/frame_cost.h"
#include "core/ops/rng.h"
#include "core/plan/mpc_search.h"
#include "server/frame_encoding.h"
#include "server/planner_core.h"
#include "server/planner_core_parts.h"

namespace sparseplan::server {
namespace {

std::string NewSessionId() {
  static std::atomic<uint64_t> counter{0};
  Rng rng(static_cast<uint64_t>(Clock::now().time_since_epoch().count()) ^ (counter.fetch_add(1) << 32));
  return absl::StrCat("s-", absl::Hex(rng.Next(), absl::kZeroPad16));
}

}  // namespace

absl::StatusOr<std::shared_ptr<Session>> PlannerCore::Open(const v1::OpenSession& open,
                                                           const CallContext& call,
                                                           v1::SessionOpened* opened) {
  auto hosted = GetModel(models_, open.model());
  if (!hosted.ok()) return hosted.status();
  const WorldModel& model = *(*hosted)->model;
  const io::ModelConfig& c = model.config();
  auto settings = DecodeSettings(open.settings());
  if (!settings.ok()) return settings.status();
  if (absl::Status st = CheckSessionId(open.session_id(), "open.session_id"); !st.ok()) return st;
  const int max_chunk = settings->cem.horizon * c.frameskip;
  if (open.chunk_size() < 0 || open.chunk_size() > max_chunk) {
    return absl::InvalidArgumentError(
        absl::StrCat("open.chunk_size: ", open.chunk_size(), " outside 0..", max_chunk));
  }
  auto session = std::make_shared<Session>();
  session->id = open.session_id().empty() ? NewSessionId() : open.session_id();
  session->model = *hosted;
  session->settings = *settings;
  session->chunk_size = open.chunk_size() == 0 ? max_chunk : open.chunk_size();

  // Goal and optional resumption history, encoded together.
  const v1::History& history = open.history();
  const int F0 = history.observations_size();
  if (F0 > 0) {
    if (absl::Status st = CheckHistory(history, c.predictor.num_hist, c.frameskip, "open.history");
        !st.ok()) {
      return st;
    }
  }
  auto actions =
      DecodeActions(model, history.executed_actions(),
                    F0 > 0 ? static_cast<int64_t>(F0 - 1) * c.frameskip : 0, "open.history.executed_actions");
  if (!actions.ok()) return actions.status();
  std::vector<FrameInput> inputs{{&open.goal().image(), &open.goal().proprio(), "open.goal"}};
  for (int i = 0; i < F0; ++i) {
    inputs.push_back({&history.observations(i).image(), &history.observations(i).proprio(),
                      absl::StrCat("open.history.observations[", i, "]")});
  }
  TimingsAcc timings;
  auto frames = EncodeFrames(model, options_.limits, inputs, call, &timings);
  if (!frames.ok()) return frames.status();
  {
    absl::MutexLock lock(&session->mu);
    session->goal = std::move((*frames)[0]);
    for (int i = 0; i < F0; ++i) {
      EncodedFrame f = std::move((*frames)[i + 1]);
      f.timestep = history.observations(i).timestep();
      session->last_timestep = f.timestep;
      session->frames[f.timestep] = std::move(f);
    }
    // Raw executed actions between the resent frames, by timestep.
    const int A = c.action.dim;
    const v1::FloatArray& raw = history.executed_actions();
    for (int64_t r = 0; F0 > 1 && r < static_cast<int64_t>(F0 - 1) * c.frameskip; ++r) {
      session->actions[history.observations(0).timestep() + r] =
          std::vector<float>(raw.values().begin() + r * A, raw.values().begin() + (r + 1) * A);
    }
    session->selector = std::make_unique<TokenSelector>(settings->selector, c.encoder.grid(), settings->seed);
    session->last_used = absl::Now();
  }
  if (absl::Status st = sessions_.Add(session); !st.ok()) return st;
  opened->set_session_id(session->id);
  opened->set_model_version((*hosted)->version);
  opened->set_num_hist(c.predictor.num_hist);
  opened->set_frameskip(c.frameskip);
  opened->set_action_dim(c.action.dim);
  opened->set_proprio_dim(c.proprio.dim);
  opened->set_image_size(c.encoder.image_size);
  opened->set_stop_cost((*hosted)->stop_cost);
  return session;
}

absl::StatusOr<v1::ActionChunkReply> PlannerCore::Observe(Session& session,
                                                          const v1::StreamObservation& request,
                                                          const CallContext& call) {
  const auto start = Clock::now();
  ExpectedJob expected(batcher_);
  TimingsAcc timings;
  const std::shared_ptr<const HostedModel> hosted = session.model;
  const WorldModel& model = *hosted->model;
  const io::ModelConfig& c = model.config();
  const int fs = c.frameskip;
  const v1::Observation& obs = request.observation();
  if (request.has_latency_budget_ms() &&
      !(request.latency_budget_ms() > 0 && request.latency_budget_ms() <= 3.6e6)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "observation.latency_budget_ms: ", request.latency_budget_ms(), " outside (0, 3600000]"));
  }
  const int64_t t = obs.timestep();
  int64_t last_timestep = 0;
  {
    absl::MutexLock lock(&session.mu);
    session.last_used = absl::Now();
    last_timestep = session.last_timestep;
  }
  if (t < 0) return absl::InvalidArgumentError("observation.timestep: must be >= 0");
  if (t <= last_timestep) {
    return absl::InvalidArgumentError(absl::StrCat(
        "observation.timestep: ", t, " is not after the session's last observation (", last_timestep, ")"));
  }
  if (t - std::max<int64_t>(last_timestep, 0) > (int64_t{1} << 40)) {
    return absl::InvalidArgumentError("observation.timestep: implausible jump");
  }
  // Executed actions end at t: row i was executed at timestep t - n + i.
  int64_t n = 0;
  if (request.executed_actions().values_size() > 0 || request.executed_actions().shape_size() > 0) {
    auto decoded = DecodeActions(model, request.executed_actions(), -1, "observation.executed_actions");
    if (!decoded.ok()) return decoded.status();
    n = request.executed_actions().shape(0);
    if (last_timestep >= 0 && n > t - last_timestep) {
      return absl::InvalidArgumentError(absl::StrCat("observation.executed_actions: ", n,
                                                     " actions but only ", t - last_timestep,
                                                     " timesteps passed since the last observation"));
    }
    if (n > t) return absl::InvalidArgumentError("observation.executed_actions: more actions than timesteps");
  }
  int K = 0, H = 0;
  std::vector<float> candidates;
  if (request.has_candidates()) {
    auto decoded = DecodeCandidates(model, request.candidates(), options_.limits, &K, &H);
    if (!decoded.ok()) return decoded.status();
    candidates = std::move(*decoded);
  }
  // Real-time chunking: the actions the robot executes before this reply can reach it.
  std::vector<float> pinned;
  if (request.queued_actions().shape_size() > 0 || request.queued_actions().values_size() > 0) {
    if (!candidates.empty()) {
      return absl::InvalidArgumentError(
          "observation.queued_actions: not with candidates (a ranked candidate is returned as given)");
    }
    auto decoded = DecodeActions(model, request.queued_actions(), -1, "observation.queued_actions");
    if (!decoded.ok()) return decoded.status();
    const int64_t rows = static_cast<int64_t>(session.settings.cem.horizon) * fs;
    if (request.queued_actions().shape(0) >= rows) {
      return absl::InvalidArgumentError(
          absl::StrCat("observation.queued_actions.shape[0]: ", request.queued_actions().shape(0),
                       " actions, but the plan has ", rows, " rows (horizon ", session.settings.cem.horizon,
                       " x frameskip ", fs, "); at most ", rows - 1, " can be queued"));
    }
    pinned = std::move(*decoded);
  }
  std::vector<DecodedImage> shown;  // the decoded frame, kept for the web view
  auto frames = EncodeFrames(model, options_.limits, {{&obs.image(), &obs.proprio(), "observation"}}, call,
                             &timings, &shown);
  if (!frames.ok()) return frames.status();

  DecodedSettings s = session.settings;
  if (request.has_latency_budget_ms()) {  // this observation's deadline replaces the session's choice
    s.has_drop_ratio = false;
    s.has_budget = true;
    s.latency_budget_ms = request.latency_budget_ms();
  }
  // Only now, with everything validated, does the session change. The new entries are all after the
  // previous observation, so a failed imagination (overload, deadline) can take them out again and
  // the client may resend the same observation.
  ContextBuffers h;
  std::vector<float> warm;
  std::unique_ptr<PreparedImagination> prepared;
  EncodedFrame frame = std::move((*frames)[0]);
  frame.timestep = t;
  {
    absl::MutexLock lock(&session.mu);
    if (session.last_timestep != last_timestep) {
      return absl::FailedPreconditionError(
          "observation: another observation of this session arrived meanwhile");
    }
    session.Record(std::move(frame), request.executed_actions().values().data(), n);
    h = session.Window(t);
    if (candidates.empty() && s.warm_start) warm = session.WarmStart(t, s.cem.horizon);
    ImagineRequest r;
    r.hosted = hosted;
    r.context = h.Context();
    r.settings = s;
    r.cls_attention = h.last_cls_attention;
    r.candidates = candidates.empty() ? nullptr : candidates.data();
    r.K = K;
    r.H = H;
    r.cem_seed = MpcStepSeed(s.cem.seed, session.plans);
    r.warm_start = warm;
    r.pinned = pinned;
    auto p = imagination_.Prepare(r, *session.selector, call);  // advances the session's selector
    if (!p.ok()) {
      session.Unrecord(t, n, last_timestep);
      return p.status();
    }
    prepared = *std::move(p);
    session.imagining = true;  // not idle while the lock is free
  }
  auto im = imagination_.Run(*prepared, call, &timings, &expected);  // without the session's lock
  absl::MutexLock lock(&session.mu);
  session.imagining = false;
  session.last_used = absl::Now();
  if (!im.ok()) {
    session.Unrecord(t, n, last_timestep);
    return im.status();
  }
  session.Prune(t);

  v1::ActionChunkReply reply;
  reply.set_observation_timestep(t);
  if (!candidates.empty()) {
    SetBestCandidateChunk(t, model, *im, request.candidates(),
                          std::min<int64_t>(static_cast<int64_t>(H) * fs, session.chunk_size),
                          reply.mutable_chunk());
  } else {
    session.warm_plan = im->plan;
    session.warm_plan_timestep = t;
    ++session.plans;
    SetPlanChunk(t, model, *im, session.chunk_size, reply.mutable_chunk());
  }
  const EncodedFrame& now = session.frames.at(t);
  reply.set_observed_cost(
      static_cast<float>(FrameCost(model, now.visual.data(), session.goal.visual.data(), {},
                                   EmbedNormalizedProprio(model, now.proprio.data()),
                                   EmbedNormalizedProprio(model, session.goal.proprio.data()), s.alpha)));
  FillReport(*im, s, model.predictor_tokens(), reply.mutable_imagination());
  FillTimings(timings, start, reply.mutable_timings());
  session.view.Note(ViewOfReply(*im, c, reply, std::move(shown.front())));
  return reply;
}

}  // namespace sparseplan::server
