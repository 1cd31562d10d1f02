// PlannerCore's construction and what its one-shot calls and Stream sessions share (request checks,
// reply parts). Rank and Plan are in planner_one_shot.cc, Open and Observe in planner_stream.cc.
#include "server/planner_core.h"

#include <vector>

#include "absl/strings/str_cat.h"
#include "server/planner_core_parts.h"

namespace sparseplan::server {

PlannerCore::PlannerCore(const PlannerCoreOptions& options, ModelRepository& models, Batcher& batcher,
                         SessionStore& sessions)
    : options_(options),
      models_(models),
      batcher_(batcher),
      sessions_(sessions),
      goal_cache_(options.goal_cache),
      imagination_(options.imagination, batcher) {}

void FillTimings(const TimingsAcc& t, Clock::time_point start, v1::ServerTimings* out) {
  out->set_queue_ms(t.queue * 1e3);
  out->set_decode_ms(t.decode * 1e3);
  out->set_encode_ms(t.encode * 1e3);
  out->set_imagine_ms(t.imagine * 1e3);
  out->set_total_ms(SecondsSince(start) * 1e3);
}

void FillReport(const Imagined& im, const DecodedSettings& s, int T, v1::ImaginationReport* out) {
  out->set_drop_ratio(im.subset.drop_ratio());
  out->set_tokens_kept(im.subset.size());
  out->set_tokens_total(T);
  out->set_selector(SelectorKindName(im.single_token ? SelectorKind::kFull : s.selector));
  out->set_chosen_by_budget(im.chosen_by_budget);
  out->set_predictor_calls(im.predictor_calls);
  out->set_batched_with(im.batched_with);
  out->set_cem_iterations(im.cem_iterations);
}

void SetChunk(int64_t start, const float* raw, int64_t rows, int A, float cost, int index,
              v1::ActionChunk* c) {
  c->set_start_timestep(start);
  c->mutable_actions()->add_shape(rows);
  c->mutable_actions()->add_shape(A);
  c->mutable_actions()->mutable_values()->Add(raw, raw + rows * A);
  c->set_cost(cost);
  c->set_candidate_index(index);
}

void SetPlanChunk(int64_t start, const WorldModel& model, const Imagined& im, int64_t rows,
                  v1::ActionChunk* c) {
  SetChunk(start, im.raw_plan.data(), rows, model.config().action.dim, im.best_costs.back(), -1, c);
}

void SetBestCandidateChunk(int64_t start, const WorldModel& model, const Imagined& im,
                           const v1::FloatArray& candidates, int64_t rows, v1::ActionChunk* c) {
  const int A = model.config().action.dim;
  const int best = im.order[0];
  const int64_t candidate_rows = candidates.shape(1);
  SetChunk(start, candidates.values().data() + best * candidate_rows * A, rows, A, im.costs[best], best, c);
}

absl::StatusOr<std::shared_ptr<const HostedModel>> GetModel(ModelRepository& models,
                                                            const v1::ModelRef& ref) {
  return models.Get(ref.name().empty() ? "default" : ref.name(), ref.version());
}

absl::Status CheckHistory(const v1::History& history, int num_hist, int frameskip, const std::string& field) {
  const int n = history.observations_size();
  if (n < 1 || n > num_hist) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".observations: ", n, " observations, the model takes 1..", num_hist));
  }
  for (int i = 0; i < n; ++i) {
    if (history.observations(i).timestep() < 0) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".observations[", i, "].timestep: must be >= 0"));
    }
    if (i > 0 && history.observations(i).timestep() - history.observations(i - 1).timestep() != frameskip) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".observations[", i, "].timestep: ", history.observations(i).timestep(),
                       " after ", history.observations(i - 1).timestep(), ": frames must be frameskip (",
                       frameskip, ") steps apart"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckSessionId(const std::string& session_id, const std::string& field) {
  if (session_id.size() > 128)
    return absl::InvalidArgumentError(absl::StrCat(field, ": longer than 128 bytes"));
  return absl::OkStatus();
}

}  // namespace sparseplan::server
