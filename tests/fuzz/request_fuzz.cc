// libFuzzer target for the request handlers, on an in-process core with a tiny random model. The first
// byte selects what the rest is:
//   0, 1, 2  a RankRequest, PlanRequest or StreamRequest in protobuf bytes, through the decode + validate
//            functions (server/request_decoder.h) and PlannerCore::Rank / Plan / Open + Observe;
//   3        a Stream message sequence: chunks of [2-byte little-endian length][StreamRequest bytes] on one
//            session, as services.cc drives them (an open, then observations, in order);
//   4, 5     a JSON body as the gateway receives it (server/json_mapping.h ParseJsonBody) for Rank / Plan,
//            then the handler;
//   6        an HTTP request head as the gateway's listener sees it (server/http_head.h).
// Any input must give a Status, never a crash, a sanitizer report or a hang.
#include <stdlib.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "server/http_head.h"
#include "server/json_mapping.h"
#include "server/planner_core.h"

namespace sparseplan::server {
namespace {

// A few-thousand-parameter model with the small preset's inputs (2-d actions in [-1, 1], frameskip 5,
// 4-d proprio, num_hist 3) at 16 px, so one request runs in well under a millisecond.
io::ModelConfig TinyConfig() {
  io::ModelConfig c = io::SmallConfig();
  c.name = "tiny";
  c.encoder.image_size = 16;
  c.encoder.patch_size = 8;
  c.encoder.width = 16;
  c.encoder.depth = 1;
  c.encoder.heads = 2;
  c.encoder.mlp_width = 32;
  c.encoder.pos_embed_grid = 2;
  c.predictor.depth = 1;
  c.predictor.heads = 2;
  c.predictor.dim_head = 8;
  c.predictor.mlp_width = 32;
  return c;
}

// Everything a PlannerCore needs, built once per process.
struct Harness {
  Harness() : pool(1), batcher(BatcherOptions{true, 4096, 0, 64}, pool), sessions(SessionStoreOptions{}) {
    char dir[] = "/tmp/request_fuzz-XXXXXX";
    if (mkdtemp(dir) == nullptr) abort();
    bundle_dir = dir;
    if (!io::WriteModelBundle(*io::MakeRandomModelBundle(TinyConfig(), 7), bundle_dir).ok()) abort();
    ModelRepositoryOptions mo;
    mo.default_model_dir = bundle_dir;
    mo.calibrate = false;
    auto repo = ModelRepository::Create(mo, pool);
    if (!repo.ok()) {
      std::fprintf(stderr, "request_fuzz: %s\n", std::string(repo.status().message()).c_str());
      abort();
    }
    models = std::move(*repo);
    PlannerCoreOptions po;
    // Small limits keep each input cheap; the validation paths are the same.
    po.limits.max_image_bytes = 1 << 16;
    po.limits.max_image_side = 64;
    po.limits.max_candidates = 8;
    core = std::make_unique<PlannerCore>(po, *models, batcher, sessions);
    model = *models->Get("default", "");
  }
  ~Harness() {
    std::error_code ec;
    std::filesystem::remove_all(bundle_dir, ec);
  }

  ComputePool pool;
  std::unique_ptr<ModelRepository> models;
  Batcher batcher;
  SessionStore sessions;
  std::unique_ptr<PlannerCore> core;
  std::shared_ptr<const HostedModel> model;
  std::string bundle_dir;
};

Harness& Get() {
  static Harness* h = new Harness();  // never destroyed: the batcher thread outlives libFuzzer's exit
  return *h;
}

// Caps the work of valid settings so one input stays cheap (invalid ones are left for the decoder).
void CapCost(v1::PlanningSettings* s) {
  v1::CemSettings* c = s->mutable_cem();
  if (c->samples() > 8) c->set_samples(8);
  if (c->topk() > 8) c->set_topk(8);
  if (c->iterations() > 2 || c->iterations() == 0) c->set_iterations(2);
  if (c->horizon() > 4 || c->horizon() == 0) c->set_horizon(c->horizon() == 0 ? 0 : 4);
  if (c->samples() == 0) c->set_samples(8);
  if (c->topk() == 0) c->set_topk(2);
  if (c->execute_steps() > 4) c->set_execute_steps(4);
}

// The decode and validate functions on their own, with the field names a request would give them.
void DecodeAll(const WorldModel& model, const v1::History& history, const v1::Goal& goal,
               const v1::PlanningSettings& settings, const v1::FloatArray* candidates,
               const DecodeLimits& limits) {
  (void)DecodeSettings(settings);
  const int size = model.config().encoder.image_size;
  for (int i = 0; i < history.observations_size(); ++i) {
    (void)DecodeImage(history.observations(i).image(), size, limits, "history.observations.image");
    (void)DecodeProprio(model, history.observations(i).proprio(), "history.observations.proprio");
  }
  (void)DecodeImage(goal.image(), size, limits, "goal.image");
  (void)DecodeProprio(model, goal.proprio(), "goal.proprio");
  (void)CheckFloatArray(history.executed_actions(), 2, "history.executed_actions");
  (void)DecodeActions(model, history.executed_actions(), -1, "history.executed_actions");
  const int64_t rows = history.observations_size() > 0
                           ? static_cast<int64_t>(history.observations_size() - 1) * model.config().frameskip
                           : 0;
  (void)DecodeActions(model, history.executed_actions(), rows, "history.executed_actions");
  if (candidates != nullptr) {
    (void)CheckFloatArray(*candidates, 3, "candidates");
    int K = 0, H = 0;
    auto decoded = DecodeCandidates(model, *candidates, limits, &K, &H);
    if (decoded.ok() &&
        static_cast<int64_t>(decoded->size()) != static_cast<int64_t>(K) * H * model.step_action_dim()) {
      abort();  // the contract: (K, H, fs*A) values
    }
  }
}

v1::Observation FixedObservation(int64_t timestep) {
  v1::Observation o;
  v1::RawImage* raw = o.mutable_image()->mutable_raw();
  raw->set_width(16);
  raw->set_height(16);
  raw->set_channels(3);
  raw->set_data(std::string(16 * 16 * 3, '\x40'));
  for (int i = 0; i < 4; ++i) o.add_proprio(0.1f * i);
  o.set_timestep(timestep);
  return o;
}

}  // namespace
}  // namespace sparseplan::server

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace sparseplan::server;
  using sparseplan::v1::OpenSession;
  if (size < 1) return 0;
  Harness& h = Get();
  const sparseplan::WorldModel& model = *h.model->model;
  const DecodeLimits limits{1 << 16, 64, 8};
  CallContext call;
  call.client_id = "fuzz";
  call.deadline = absl::Now() + absl::Seconds(30);
  const uint8_t* body = data + 1;
  const int body_size = static_cast<int>(size - 1);
  std::string bytes(reinterpret_cast<const char*>(body), body_size);
  int width = 0, height = 0;
  (void)ReadEncodedImageSize(bytes, &width, &height);

  switch (data[0] % 7) {
    case 0: {
      sparseplan::v1::RankRequest request;
      if (!request.ParseFromArray(body, body_size)) return 0;
      DecodeAll(model, request.history(), request.goal(), request.settings(), &request.candidates(), limits);
      CapCost(request.mutable_settings());
      auto response = h.core->Rank(request, call);
      if (response.ok() && response->ranked_size() != request.candidates().shape(0)) abort();
      break;
    }
    case 1: {
      sparseplan::v1::PlanRequest request;
      if (!request.ParseFromArray(body, body_size)) return 0;
      DecodeAll(model, request.history(), request.goal(), request.settings(), nullptr, limits);
      CapCost(request.mutable_settings());
      auto response = h.core->Plan(request, call);
      if (response.ok() && response->chunk().actions().shape_size() != 2) abort();
      break;
    }
    case 2: {
      sparseplan::v1::StreamRequest request;
      if (!request.ParseFromArray(body, body_size)) return 0;
      OpenSession open;
      sparseplan::v1::StreamObservation observation;
      if (request.has_open()) {
        open = request.open();
        DecodeAll(model, open.history(), open.goal(), open.settings(), nullptr, limits);
        CapCost(open.mutable_settings());
        *observation.mutable_observation() = FixedObservation(1 << 20);
      } else {
        // A fuzzed observation on a fresh, valid session.
        *open.mutable_goal()->mutable_image() = FixedObservation(0).image();
        for (int i = 0; i < 4; ++i) open.mutable_goal()->add_proprio(0.0f);
        open.mutable_settings()->mutable_cem()->set_samples(4);
        open.mutable_settings()->mutable_cem()->set_topk(2);
        open.mutable_settings()->mutable_cem()->set_iterations(1);
        open.mutable_settings()->mutable_cem()->set_horizon(2);
        observation = request.observation();
        if (observation.has_candidates()) (void)CheckFloatArray(observation.candidates(), 3, "candidates");
      }
      sparseplan::v1::SessionOpened opened;
      auto session = h.core->Open(open, call, &opened);
      if (!session.ok()) break;
      auto reply = h.core->Observe(**session, observation, call);
      if (reply.ok() && reply->observation_timestep() != observation.observation().timestep()) abort();
      h.core->Close(**session);
      break;
    }
    case 3: {
      // The message sequence of one Stream call: the first must open, the rest observe in order; the
      // handler's first error ends the stream, as in services.cc.
      std::shared_ptr<Session> session;
      size_t at = 0;
      for (int n = 0; n < 8 && at + 2 <= bytes.size(); ++n) {
        const size_t len =
            static_cast<uint8_t>(bytes[at]) | (static_cast<size_t>(static_cast<uint8_t>(bytes[at + 1])) << 8);
        at += 2;
        sparseplan::v1::StreamRequest request;
        if (at + len > bytes.size() || !request.ParseFromArray(bytes.data() + at, static_cast<int>(len)))
          break;
        at += len;
        if (session == nullptr) {
          if (!request.has_open()) break;
          OpenSession open = request.open();
          CapCost(open.mutable_settings());
          sparseplan::v1::SessionOpened opened;
          auto opened_session = h.core->Open(open, call, &opened);
          if (!opened_session.ok()) break;
          session = *opened_session;
          continue;
        }
        if (!request.has_observation()) break;
        auto reply = h.core->Observe(*session, request.observation(), call);
        if (!reply.ok()) break;
        if (reply->observation_timestep() != request.observation().observation().timestep()) abort();
      }
      if (session != nullptr) h.core->Close(*session);
      break;
    }
    case 4: {
      sparseplan::v1::RankRequest request;
      if (!ParseJsonBody(bytes, &request).ok()) return 0;
      CapCost(request.mutable_settings());
      auto response = h.core->Rank(request, call);
      if (response.ok() && response->ranked_size() != request.candidates().shape(0)) abort();
      if (response.ok() && !PrintJson(*response).ok()) abort();
      break;
    }
    case 5: {
      sparseplan::v1::PlanRequest request;
      if (!ParseJsonBody(bytes, &request).ok()) return 0;
      CapCost(request.mutable_settings());
      auto response = h.core->Plan(request, call);
      if (response.ok() && !PrintJson(*response).ok()) abort();
      break;
    }
    case 6: {
      const size_t head = RequestHeadLength(bytes);
      if (head > bytes.size()) abort();
      const absl::Status st = CheckRequestHead(bytes.substr(0, head == 0 ? bytes.size() : head), 1 << 20);
      if (!st.ok() && st.message().empty()) abort();  // every refusal says why
      (void)StatusJson(st);
      break;
    }
  }
  return 0;
}
