#include "server/web_view.h"

#include <algorithm>
#include <memory>
#include <utility>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "core/ops/percentile.h"
#include "nlohmann/json.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "server/error_text.h"
#include "server/model_description.h"

namespace sparseplan::server {
namespace {

using nlohmann::json;

// What the view needs of a session, copied under its lock.
struct SessionCopy {
  std::string id, model, version, selector;
  int chunk_size = 0;
  int64_t last_timestep = -1;
  uint64_t plans = 0;
  absl::Time last_used;
  bool imagining = false;
  int64_t observations = 0;
  std::vector<double> latencies_ms;
  ObservationView latest;  // in full only with `full`; else its timestep and drop ratio
};

SessionCopy CopyOf(Session& s, bool full) {
  SessionCopy c;
  c.id = s.id;  // set by Open, then constant
  c.model = s.model->name;
  c.version = s.model->version;
  c.selector = SelectorKindName(s.settings.selector);
  c.chunk_size = s.chunk_size;
  absl::MutexLock lock(&s.mu);
  c.last_timestep = s.last_timestep;
  c.plans = s.plans;
  c.last_used = s.last_used;
  c.imagining = s.imagining;
  c.observations = s.view.observations;
  c.latencies_ms.assign(s.view.latencies_ms.begin(), s.view.latencies_ms.end());
  if (full) {
    c.latest = s.view.latest;
  } else {
    c.latest.timestep = s.view.latest.timestep;
    c.latest.drop_ratio = s.view.latest.drop_ratio;
  }
  return c;
}

json LatencyJson(const std::vector<double>& ms, bool recent) {
  json j = {{"count", ms.size()},
            {"p50", Percentile(ms, 50)},
            {"p90", Percentile(ms, 90)},
            {"p99", Percentile(ms, 99)}};
  if (recent) j["recent"] = ms;
  return j;
}

// The entry of ViewSessionsJson; ViewSessionJson adds to it.
json SummaryJson(const SessionCopy& c, absl::Time now, bool recent_latencies) {
  const bool answered = c.latest.timestep >= 0;
  return {{"id", c.id},
          {"model", c.model},
          {"version", c.version},
          {"observations", c.observations},
          {"lastTimestep", c.last_timestep},
          {"dropRatio", answered ? json(c.latest.drop_ratio) : json(nullptr)},
          {"latencyMs", LatencyJson(c.latencies_ms, recent_latencies)},
          {"idleSeconds", absl::ToDoubleSeconds(now - c.last_used)},
          {"imagining", c.imagining}};
}

// The frame as a base64 PNG; null when none was kept or it cannot be encoded.
json FrameJson(const DecodedImage& frame) {
  if (frame.size <= 0 || frame.pixels.size() != static_cast<size_t>(frame.size) * frame.size * 3)
    return nullptr;
  cv::Mat rgb(frame.size, frame.size, CV_8UC3, const_cast<uint8_t*>(frame.pixels.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> png;
  if (!cv::imencode(".png", bgr, png)) return nullptr;
  return {
      {"width", frame.size},
      {"height", frame.size},
      {"png", absl::Base64Escape(absl::string_view(reinterpret_cast<const char*>(png.data()), png.size()))}};
}

json LatestJson(const ObservationView& v) {
  if (v.timestep < 0) return nullptr;
  const v1::ServerTimings& t = v.timings;
  return {{"timestep", v.timestep},
          {"frame", FrameJson(v.frame)},
          {"tokens",
           {{"grid", v.grid},
            {"total", v.num_patches},
            {"kept", v.kept_tokens},
            {"singleToken", v.single_token}}},
          {"plan",
           {{"kind", v.ranked ? "ranking" : "cem"},
            {"costs", v.costs},
            {"iterationBest", v.iteration_best},
            {"bestIndex", v.best_index},
            {"cemIterations", v.cem_iterations}}},
          {"dropRatio", v.drop_ratio},
          {"chosenByBudget", v.chosen_by_budget},
          {"observedCost", v.observed_cost},
          {"timingsMs",
           {{"queue", t.queue_ms()},
            {"decode", t.decode_ms()},
            {"encode", t.encode_ms()},
            {"imagine", t.imagine_ms()},
            {"total", t.total_ms()}}}};
}

// Replace, not throw, on invalid UTF-8: session ids are the clients' bytes.
std::string Dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

}  // namespace

std::string ViewSessionsJson(const SessionStore& sessions, const ModelRepository& models) {
  json model_list = json::array();
  const v1::ListModelsResponse served = ListModels(models);
  for (const v1::ModelDescription& m : served.models()) {
    model_list.push_back({{"name", m.name()},
                          {"version", m.version()},
                          {"state", m.state()},
                          {"imageSize", m.image_size()},
                          {"numPatches", m.num_patches()},
                          {"source", m.source()}});
  }
  std::vector<SessionCopy> copies;
  const std::vector<std::shared_ptr<Session>> held = sessions.List();
  for (const std::shared_ptr<Session>& s : held) copies.push_back(CopyOf(*s, /*full=*/false));
  std::sort(copies.begin(), copies.end(), [](const SessionCopy& a, const SessionCopy& b) {
    return a.last_used != b.last_used ? a.last_used > b.last_used : a.id < b.id;
  });
  const absl::Time now = absl::Now();
  json session_list = json::array();
  for (size_t i = 0; i < copies.size() && i < static_cast<size_t>(kMaxViewedSessions); ++i) {
    session_list.push_back(SummaryJson(copies[i], now, /*recent_latencies=*/false));
  }
  return Dump({{"models", model_list}, {"sessions", session_list}, {"sessionsHeld", held.size()}});
}

absl::StatusOr<std::string> ViewSessionJson(const SessionStore& sessions, const std::string& id) {
  const std::shared_ptr<Session> session = sessions.Find(id);
  if (session == nullptr) {
    return absl::NotFoundError(absl::StrCat("session_id: no session ", ErrorValue(id),
                                            " on this server (a session lives on the replica its robot "
                                            "streams to, until its stream ends or it idles out)"));
  }
  const SessionCopy c = CopyOf(*session, /*full=*/true);
  json j = SummaryJson(c, absl::Now(), /*recent_latencies=*/true);
  j["selector"] = c.selector;
  j["chunkSize"] = c.chunk_size;
  j["plans"] = c.plans;
  j["latest"] = LatestJson(c.latest);
  return Dump(j);
}

}  // namespace sparseplan::server
