#include "loadtest/synthetic_robot.h"

#include <chrono>
#include <string>
#include <utility>

namespace sparseplan::loadtest {
namespace {

// A (size, size, 3) raw frame, different for each robot and step.
v1::Image SyntheticImage(int size, int robot, int step) {
  v1::Image img;
  v1::RawImage* raw = img.mutable_raw();
  raw->set_width(size);
  raw->set_height(size);
  raw->set_channels(3);
  std::string data(static_cast<size_t>(size) * size * 3, 0);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      char* p = &data[(static_cast<size_t>(y) * size + x) * 3];
      p[0] = static_cast<char>((x * 4 + robot * 13 + step) & 0xff);
      p[1] = static_cast<char>((y * 4 + robot * 7) & 0xff);
      p[2] = static_cast<char>(90);
    }
  raw->set_data(std::move(data));
  return img;
}

// `s`'s server side from a response's timings and imagination report.
void Record(const v1::ServerTimings& t, const v1::ImaginationReport& im, Sample* s) {
  s->server_queue_ms = t.queue_ms();
  s->server_total_ms = t.total_ms();
  s->server_decode_ms = t.decode_ms();
  s->server_encode_ms = t.encode_ms();
  s->server_imagine_ms = t.imagine_ms();
  s->batched_with = im.batched_with();
}

// (K, H * frameskip, action_dim) uniform random candidates within the action bounds.
void RandomCandidates(const LoadgenOptions& o, const ModelShape& m, std::mt19937_64& rng, v1::FloatArray* c) {
  const int rows = o.horizon * m.frameskip;
  c->add_shape(o.candidates);
  c->add_shape(rows);
  c->add_shape(m.action_dim);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int k = 0; k < o.candidates * rows; ++k)
    for (int a = 0; a < m.action_dim; ++a) c->add_values(m.low[a] + (m.high[a] - m.low[a]) * u(rng));
}

// The settings of robot `robot`'s request at `step` (its seed differs per robot and step).
v1::PlanningSettings Settings(const LoadgenOptions& o, int robot, int step) {
  v1::PlanningSettings settings;
  settings.set_drop_ratio(o.drop_ratio);
  settings.set_seed(o.seed + robot * 1000003ull + step);
  settings.mutable_cem()->set_horizon(o.horizon);
  settings.mutable_cem()->set_samples(o.cem_samples);
  settings.mutable_cem()->set_topk(o.cem_topk);
  settings.mutable_cem()->set_iterations(o.cem_iterations);
  return settings;
}

}  // namespace

v1::Goal RobotGoal(const ModelShape& m, int robot) {
  v1::Goal goal;
  *goal.mutable_image() = SyntheticImage(m.image_size, robot + 1000, 0);
  for (int i = 0; i < m.proprio_dim; ++i) goal.add_proprio(0.5f);
  return goal;
}

StreamSession::StreamSession(v1::Planner::Stub& stub, const LoadgenOptions& o, const ModelShape& m, int robot,
                             const v1::Goal& goal)
    : o_(o), m_(m), robot_(robot) {
  if (!o.api_key.empty()) ctx_.AddMetadata("x-api-key", o.api_key);
  stream_ = stub.Stream(&ctx_);
  v1::StreamRequest open;
  v1::OpenSession* session = open.mutable_open();
  session->mutable_model()->set_name(o.model);
  *session->mutable_goal() = goal;
  *session->mutable_settings() = Settings(o, robot, 0);
  if (!o.no_session_id) session->set_session_id("loadgen-" + std::to_string(robot));
  v1::StreamResponse opened;
  ok_ = stream_->Write(open) && stream_->Read(&opened) && opened.has_opened();
}

bool StreamSession::Step(int step, std::mt19937_64& rng, Sample* s) {
  if (!ok_) return false;
  v1::StreamRequest req;
  v1::StreamObservation* so = req.mutable_observation();
  v1::Observation* obs = so->mutable_observation();
  *obs->mutable_image() = SyntheticImage(m_.image_size, robot_, step);
  for (int i = 0; i < m_.proprio_dim; ++i) obs->add_proprio(0.0f);
  obs->set_timestep(static_cast<int64_t>(step) * m_.frameskip);
  if (step > 0) {
    v1::FloatArray* ex = so->mutable_executed_actions();
    ex->add_shape(m_.frameskip);
    ex->add_shape(m_.action_dim);
    for (int i = 0; i < m_.frameskip * m_.action_dim; ++i) ex->add_values(0.0f);
  }
  RandomCandidates(o_, m_, rng, so->mutable_candidates());
  v1::StreamResponse resp;
  ok_ = stream_->Write(req) && stream_->Read(&resp) && resp.has_chunk();
  if (ok_) Record(resp.chunk().timings(), resp.chunk().imagination(), s);
  return ok_;
}

int StreamSession::Finish() {
  if (code_ >= 0) return code_;
  stream_->WritesDone();
  v1::StreamResponse ignored;
  while (stream_->Read(&ignored)) {
  }
  const grpc::Status st = stream_->Finish();
  code_ = st.ok() && !ok_ ? grpc::StatusCode::UNKNOWN : st.error_code();
  return code_;
}

int UnaryRequest(v1::Planner::Stub& stub, const LoadgenOptions& o, const ModelShape& m, int robot, int step,
                 const v1::Goal& goal, std::mt19937_64& rng, Sample* s) {
  const std::string session_id = o.no_session_id ? "" : "loadgen-" + std::to_string(robot);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() +
                   std::chrono::microseconds(static_cast<int64_t>(o.deadline_ms * 1e3)));
  if (!o.api_key.empty()) ctx.AddMetadata("x-api-key", o.api_key);
  v1::History history;
  v1::Observation* obs = history.add_observations();
  *obs->mutable_image() = SyntheticImage(m.image_size, robot, step);
  for (int i = 0; i < m.proprio_dim; ++i) obs->add_proprio(0.0f);
  obs->set_timestep(step);
  const v1::PlanningSettings settings = Settings(o, robot, step);
  grpc::Status st;
  if (o.mode == "plan") {
    v1::PlanRequest req;
    req.mutable_model()->set_name(o.model);
    *req.mutable_history() = history;
    *req.mutable_goal() = goal;
    *req.mutable_settings() = settings;
    req.set_session_id(session_id);
    v1::PlanResponse resp;
    st = stub.Plan(&ctx, req, &resp);
    Record(resp.timings(), resp.imagination(), s);
  } else {
    v1::RankRequest req;
    req.mutable_model()->set_name(o.model);
    *req.mutable_history() = history;
    *req.mutable_goal() = goal;
    *req.mutable_settings() = settings;
    req.set_session_id(session_id);
    RandomCandidates(o, m, rng, req.mutable_candidates());
    v1::RankResponse resp;
    st = stub.Rank(&ctx, req, &resp);
    Record(resp.timings(), resp.imagination(), s);
  }
  return st.error_code();
}

}  // namespace sparseplan::loadtest
