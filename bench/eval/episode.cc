#include "bench/eval/episode.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <optional>

#include "absl/strings/str_cat.h"
#include "client/action_queue.h"
#include "sim/random.h"

namespace sparseplan::eval {
namespace {

// The episode's observed past: every env step's frame and proprio, and the action executed after it,
// for as many steps as the planner's history window reaches back.
class StepLog {
 public:
  StepLog(int frameskip, int history_frames)
      : fs_(frameskip), keep_(static_cast<size_t>(frameskip) * std::max(history_frames, 1) + 1) {}

  void Observe(int64_t t, std::vector<uint8_t> rgb, std::vector<double> proprio) {
    steps_.push_back({t, std::move(rgb), std::move(proprio), {}});
    while (steps_.size() > keep_) steps_.pop_front();
  }
  void Act(std::span<const double> action) { steps_.back().action.assign(action.begin(), action.end()); }

  // The planner's history at the newest step: frames fs apart, oldest first, each with the fs actions
  // executed after it (the newest without).
  std::vector<ObservedFrame> History(int frames) const {
    std::vector<ObservedFrame> out;
    const int64_t n = static_cast<int64_t>(steps_.size());
    for (int k = frames - 1; k >= 0; --k) {
      const int64_t idx = n - 1 - static_cast<int64_t>(k) * fs_;
      if (idx < 0) continue;
      ObservedFrame f;
      f.id = steps_[idx].t;
      f.rgb = steps_[idx].rgb;
      f.proprio = steps_[idx].proprio;
      if (k > 0) {
        for (int j = 0; j < fs_; ++j) {
          const auto& a = steps_[idx + j].action;
          f.actions_after.insert(f.actions_after.end(), a.begin(), a.end());
        }
      }
      out.push_back(std::move(f));
    }
    return out;
  }

 private:
  struct Step {
    int64_t t;
    std::vector<uint8_t> rgb;
    std::vector<double> proprio;
    std::vector<double> action;  // executed after this step's observation
  };
  int fs_;
  size_t keep_;
  std::deque<Step> steps_;
};

class Episode {
 public:
  Episode(sim::Env& env, EpisodePlanner& planner, const EpisodeSpec& spec)
      : env_(env),
        planner_(planner),
        spec_(spec),
        log_(spec.frameskip, planner.history_frames()),
        rgb_(static_cast<size_t>(env.image_size()) * env.image_size() * 3) {}

  absl::StatusOr<EpisodeResult> Run() {
    if (absl::Status st = Start(); !st.ok()) return st;
    absl::Status st = spec_.clock == Clock::kLockstep ? Lockstep() : Realtime();
    if (!st.ok()) return st;
    if (r_.stopped) {
      // A robot that stopped commands nothing for the rest of the budget while the physics runs on (a
      // moving agent coasts): "final" is judged where it then is.
      const std::vector<double> idle(env_.action_dim(), 0.0);
      while (r_.env_steps < BudgetSteps()) {
        if (absl::Status s = Act(idle, false); !s.ok()) return s;
      }
    }
    r_.final_distance = env_.DistanceToGoal(goal_.state);
    r_.final_success = env_.IsSuccess(goal_.state);
    r_.min_distance = std::min(r_.min_distance, r_.final_distance);
    return std::move(r_);
  }

 private:
  // The episode's env steps: max_mpc_steps full chunks.
  int64_t BudgetSteps() const {
    return static_cast<int64_t>(spec_.max_mpc_steps) * spec_.horizon * spec_.frameskip;
  }

  absl::Status Start() {
    auto initial = env_.Reset(spec_.reset_seed);
    if (!initial.ok()) return initial.status();
    if (spec_.reference_start) {
      if (std::optional<std::vector<double>> s = env_.SampleStartState(sim::MixSeed(spec_.reset_seed, 1))) {
        if (absl::Status st = env_.SetState(*s); !st.ok()) return st;
      }
    }
    auto goal = MakeGoalState(env_, spec_.goal, sim::MixSeed(spec_.goal_seed, 0));
    if (!goal.ok()) return goal.status();
    goal_.state = *std::move(goal);
    r_.goal_state = goal_.state;
    const std::vector<double> start = env_.State();
    goal_.rgb.resize(rgb_.size());
    if (absl::Status st = env_.SetState(goal_.state); !st.ok()) return st;
    if (absl::Status st = env_.Render(goal_.rgb); !st.ok()) return st;
    goal_.proprio = env_.Proprio();
    if (absl::Status st = env_.SetState(start); !st.ok()) return st;
    if (absl::Status st = planner_.StartEpisode(spec_.reset_seed, goal_); !st.ok()) return st;
    r_.initial_distance = r_.min_distance = env_.DistanceToGoal(goal_.state);
    return Observe(true);
  }

  // Logs the current frame (rendered only when the history or the recording needs it).
  absl::Status Observe(bool needed) {
    if (needed || spec_.record_frames) {
      if (absl::Status st = env_.Render(rgb_); !st.ok()) return st;
    }
    if (spec_.record_frames) r_.frames.push_back(rgb_);
    log_.Observe(r_.env_steps, needed ? rgb_ : std::vector<uint8_t>(), env_.Proprio());
    return absl::OkStatus();
  }

  absl::Status Act(std::span<const double> action, bool observe_every_step) {
    log_.Act(action);
    auto obs = env_.Step(action);
    if (!obs.ok()) return obs.status();
    ++r_.env_steps;
    r_.min_distance = std::min(r_.min_distance, env_.DistanceToGoal(goal_.state));
    return Observe(observe_every_step || r_.env_steps % spec_.frameskip == 0);
  }

  absl::StatusOr<PlanResult> PlanNow(std::span<const double> queued = {}) {
    const std::vector<ObservedFrame> history = log_.History(planner_.history_frames());
    std::vector<const ObservedFrame*> ptrs;
    for (const auto& f : history) ptrs.push_back(&f);
    auto plan = planner_.Plan(ptrs, env_.State(), queued);
    if (!plan.ok()) return plan.status();
    ++r_.mpc_steps;
    r_.plan_seconds.push_back(plan->seconds);
    r_.predicted_costs.push_back(plan->predicted_cost);
    r_.observed_costs.push_back(plan->observed_cost);
    r_.kept_tokens = plan->kept_tokens;
    return plan;
  }

  absl::Status Lockstep() {
    const int A = env_.action_dim();
    for (int step = 0; step < spec_.max_mpc_steps; ++step) {
      auto plan = PlanNow();
      if (!plan.ok()) return plan.status();
      if (spec_.stop.ShouldStop(plan->observed_cost)) {  // arrived: stop acting
        r_.stopped = true;
        break;
      }
      const size_t n = plan->actions.size() / A;
      for (size_t i = 0; i < n; ++i) {
        if (absl::Status st = Act(std::span<const double>(plan->actions.data() + i * A, A), false); !st.ok())
          return st;
      }
      if (env_.IsSuccess(goal_.state)) r_.reached = true;  // judged here; the planner never sees it
    }
    return absl::OkStatus();
  }

  absl::Status Realtime() {
    const int A = env_.action_dim();
    const int chunk = spec_.horizon * spec_.frameskip;
    const int64_t budget = BudgetSteps();
    const double hz = 1.0 / env_.control_dt();
    client::ActionQueue queue(A, client::AggregateFn::kWeightedAverage);
    std::vector<double> action(A);
    while (r_.env_steps < budget) {
      if (queue.size() <= spec_.queue_threshold * chunk) {
        const int64_t observed_at = r_.env_steps;
        // Real-time chunking: the queue's head, which the robot executes while the planner works, is held
        // as the plan's first rows (at most chunk - 1; the whole contiguous head, there being no budget).
        const std::vector<float> head =
            spec_.queued_actions ? queue.Head(observed_at, chunk - 1) : std::vector<float>{};
        auto plan = PlanNow(std::vector<double>(head.begin(), head.end()));
        if (!plan.ok()) return plan.status();
        if (spec_.stop.ShouldStop(plan->observed_cost)) {  // arrived when it observed: stop acting
          r_.stopped = true;
          break;
        }
        // While the planner works, the robot keeps executing its queue at the control rate.
        const int64_t ticks = static_cast<int64_t>(std::ceil(plan->seconds * hz));
        for (int64_t k = 0; k < ticks && r_.env_steps < budget; ++k) {
          if (absl::Status st = Tick(queue, action); !st.ok()) return st;
        }
        std::vector<float> rows(plan->actions.begin(), plan->actions.end());
        r_.stale_rows += queue.Merge(observed_at, rows).stale;
        if (r_.env_steps >= budget) break;
      }
      if (absl::Status st = Tick(queue, action); !st.ok()) return st;
    }
    return absl::OkStatus();
  }

  // One control tick: the queued action for this timestep, or hold still (an underrun).
  absl::Status Tick(client::ActionQueue& queue, std::vector<double>& action) {
    std::optional<std::vector<float>> next = queue.PopNext();
    if (next) {
      std::copy(next->begin(), next->end(), action.begin());
    } else {
      std::fill(action.begin(), action.end(), 0.0);
      ++r_.underruns;
    }
    if (absl::Status st = Act(action, true); !st.ok()) return st;
    if (env_.IsSuccess(goal_.state)) r_.reached = true;
    return absl::OkStatus();
  }

  sim::Env& env_;
  EpisodePlanner& planner_;
  const EpisodeSpec& spec_;
  StepLog log_;
  std::vector<uint8_t> rgb_;
  EpisodeGoal goal_;
  EpisodeResult r_;
};

}  // namespace

absl::StatusOr<EpisodeResult> RunEpisode(sim::Env& env, EpisodePlanner& planner, const EpisodeSpec& spec) {
  if (spec.frameskip < 1 || spec.max_mpc_steps < 1 || spec.horizon < 1) {
    return absl::InvalidArgumentError(absl::StrCat("episode: frameskip ", spec.frameskip, ", max_mpc_steps ",
                                                   spec.max_mpc_steps, ", horizon ", spec.horizon,
                                                   " must all be >= 1"));
  }
  Episode episode(env, planner, spec);
  return episode.Run();
}

}  // namespace sparseplan::eval
