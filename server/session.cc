#include "server/session.h"

#include <algorithm>

#include "core/model/embedders.h"
#include "core/plan/mpc_search.h"

namespace sparseplan::server {

int64_t Session::OldestUseful(int64_t t) const {
  const io::ModelConfig& c = model->model->config();
  return t - static_cast<int64_t>(c.predictor.num_hist) * c.frameskip;
}

void Session::Record(EncodedFrame frame, const float* executed, int64_t n) {
  const int A = model->model->config().action.dim;
  const int64_t t = frame.timestep;
  // Executed actions end at t: row i was executed at timestep t - n + i. Only the actions a window can
  // still use are kept (a long gap may carry many).
  for (int64_t i = std::max<int64_t>(0, OldestUseful(t) - (t - n)); i < n; ++i) {
    actions[t - n + i] = std::vector<float>(executed + i * A, executed + (i + 1) * A);
  }
  frames[t] = std::move(frame);
  last_timestep = t;
}

void Session::Unrecord(int64_t t, int64_t n, int64_t previous_timestep) {
  for (int64_t i = std::max<int64_t>(0, OldestUseful(t) - (t - n)); i < n; ++i) actions.erase(t - n + i);
  frames.erase(t);
  last_timestep = previous_timestep;
}

ContextBuffers Session::Window(int64_t t) const {
  const io::ModelConfig& c = model->model->config();
  const int A = c.action.dim, fs = c.frameskip, num_hist = c.predictor.num_hist;
  std::vector<const EncodedFrame*> window{&frames.at(t)};
  while (static_cast<int>(window.size()) < num_hist) {
    const int64_t prev = window.back()->timestep - fs;
    auto it = frames.find(prev);
    if (it == frames.end()) break;
    bool complete = true;
    for (int64_t s = prev; s < prev + fs; ++s) complete = complete && actions.count(s);
    if (!complete) break;
    window.push_back(&it->second);
  }
  std::reverse(window.begin(), window.end());
  ContextBuffers h;
  for (const EncodedFrame* f : window) h.Append(*f);
  h.actions.resize((window.size() - 1) * fs * A);
  float* out = h.actions.data();
  for (size_t i = 0; i + 1 < window.size(); ++i) {
    for (int64_t s = window[i]->timestep; s < window[i]->timestep + fs; ++s, out += A) {
      NormalizeVectors(c.action, actions.at(s).data(), A, out);
    }
  }
  h.goal_visual = goal.visual;
  h.goal_proprio = goal.proprio;
  h.last_cls_attention = window.back()->cls_attention;
  return h;
}

std::vector<float> Session::WarmStart(int64_t t, int horizon) const {
  const io::ModelConfig& c = model->model->config();
  if (warm_plan.empty() || (t - warm_plan_timestep) % c.frameskip != 0) return {};
  const int64_t shift = (t - warm_plan_timestep) / c.frameskip;
  if (shift < 1 || shift >= horizon) return {};
  return ShiftedPlan(warm_plan, static_cast<int>(shift), horizon, c.step_action_dim());
}

void Session::Prune(int64_t t) {
  const int64_t oldest = OldestUseful(t);
  frames.erase(frames.begin(), frames.lower_bound(oldest));
  actions.erase(actions.begin(), actions.lower_bound(oldest));
}

}  // namespace sparseplan::server
