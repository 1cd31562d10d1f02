#include "server/cost_model.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "core/imagine/token_subset.h"
#include "core/model/rollout.h"
#include "core/ops/rng.h"

namespace sparseplan::server {
namespace {

// Predictor rows and attention pairs of a job: per step t the window has min(num_hist, F0 + t) frames.
void Features(const RolloutShape& s, int num_hist, double* rows, double* pairs) {
  *rows = 0;
  *pairs = 0;
  for (int t = 0; t < s.horizon; ++t) {
    const int F = std::min(num_hist, s.history_frames + t);
    *rows += static_cast<double>(F) * s.kept_tokens;
    for (int f = 0; f < F; ++f) *pairs += static_cast<double>(s.kept_tokens) * (f + 1) * s.kept_tokens;
  }
  *rows *= s.candidates;
  *pairs *= s.candidates;
}

double TimeRollout(const WorldModel& model, ComputePool& pool, int keep, int candidates) {
  const io::ModelConfig& c = model.config();
  // T visual tokens per frame: P patches, or the one CLS token of a CLS-token model.
  const int T = model.predictor_tokens(), E = c.encoder.width, H = 3, fsA = model.step_action_dim();
  Rng rng(11);
  std::vector<float> visual(static_cast<size_t>(T) * E), proprio(c.proprio.dim, 0.0f);
  for (float& v : visual) v = static_cast<float>(rng.Normal());
  std::vector<float> cand(static_cast<size_t>(candidates) * H * fsA, 0.1f), costs(candidates);
  TokenSubset subset = RandomSubset(T, keep, rng);
  RolloutContext ctx{1, visual.data(), proprio.data(), nullptr, visual.data(), proprio.data(), subset.indices,
                     -1};
  RolloutProblem problem{ctx, candidates, H, cand.data(), costs.data(), nullptr};
  RolloutScratch scratch;
  RunRollouts(model, std::span<const RolloutProblem>(&problem, 1), scratch, pool);  // warm-up
  std::vector<double> times;
  for (int r = 0; r < 3; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    RunRollouts(model, std::span<const RolloutProblem>(&problem, 1), scratch, pool);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(times.begin(), times.end());
  return times[1];
}

}  // namespace

CostModel CostModel::Calibrate(const WorldModel& model, ComputePool& pool) {
  const int P = model.num_patches(), T = model.predictor_tokens(),
            num_hist = model.config().predictor.num_hist;
  // Enough candidates for stable timing at small scale, few enough to be quick at DINO-WM scale.
  const int candidates = std::clamp(static_cast<int>(2000000 / (static_cast<double>(P) * P * 6)), 1, 16);
  const double ratios[] = {0.0, 0.5, 0.8};
  if (T < 3) {
    // A CLS-token model (T = 1) or a tiny grid: too few tokens to vary by dropping, so the batch is
    // varied instead, over as many rows as the patch-token calibration would time. Rows and attention
    // pairs are then proportional, so the fit is time = c0 + c_rows * rows (pair cost folded in).
    const int full = std::max(1, candidates * P / T);
    Eigen::MatrixXd A(3, 2);
    Eigen::VectorXd b(3);
    for (int i = 0; i < 3; ++i) {
      const int k = std::max(1, static_cast<int>(full * (1.0 - ratios[i])));
      RolloutShape shape{k, 3, T, 1};
      double rows, pairs;
      Features(shape, num_hist, &rows, &pairs);
      A.row(i) << 1.0, rows;
      b(i) = TimeRollout(model, pool, T, k);
    }
    Eigen::Vector2d x = A.colPivHouseholderQr().solve(b);
    return CostModel(num_hist, std::max(0.0, x(0)), std::max(1e-12, x(1)), 0.0);
  }
  Eigen::MatrixXd A(3, 3);
  Eigen::VectorXd b(3);
  for (int i = 0; i < 3; ++i) {
    const int keep = KeptCount(T, static_cast<float>(ratios[i]));
    RolloutShape shape{candidates, 3, keep, 1};
    double rows, pairs;
    Features(shape, num_hist, &rows, &pairs);
    A.row(i) << 1.0, rows, pairs;
    b(i) = TimeRollout(model, pool, keep, candidates);
  }
  Eigen::Vector3d x = A.colPivHouseholderQr().solve(b);
  // Noise can make a coefficient negative; costs never are.
  return CostModel(num_hist, std::max(0.0, x(0)), std::max(1e-12, x(1)), std::max(0.0, x(2)));
}

double CostModel::RawPredictSeconds(const RolloutShape& shape) const {
  double rows, pairs;
  Features(shape, num_hist_, &rows, &pairs);
  return c0_ + c_rows_ * rows + c_pairs_ * pairs;
}

double CostModel::PredictSeconds(const RolloutShape& shape) const {
  return RawPredictSeconds(shape) * correction();
}

double CostModel::correction() const {
  absl::MutexLock lock(&mu_);
  return correction_;
}

void CostModel::Observe(double predicted_uncorrected, double measured_seconds) {
  if (predicted_uncorrected <= 0 || measured_seconds <= 0) return;
  const double ratio = std::clamp(measured_seconds / predicted_uncorrected, 0.1, 10.0);
  absl::MutexLock lock(&mu_);
  correction_ = 0.8 * correction_ + 0.2 * ratio;
}

void CostModel::ObserveChunk(double predicted_uncorrected, double measured_seconds) {
  if (predicted_uncorrected <= 0 || measured_seconds <= 0) return;
  const double ratio = std::clamp(measured_seconds / predicted_uncorrected, 0.1, 10.0);
  absl::MutexLock lock(&mu_);
  chunk_ratios_[chunk_count_ % kChunkWindow] = ratio;
  ++chunk_count_;
}

double CostModel::chunk_correction() const {
  absl::MutexLock lock(&mu_);
  if (chunk_count_ < kMinChunkSamples) return correction_;
  const int n = static_cast<int>(std::min<int64_t>(chunk_count_, kChunkWindow));
  std::array<double, kChunkWindow> sorted = chunk_ratios_;
  const int rank = std::min(n - 1, static_cast<int>(std::ceil(0.99 * n)) - 1);
  std::nth_element(sorted.begin(), sorted.begin() + rank, sorted.begin() + n);
  return std::max(correction_, sorted[rank]);
}

BudgetChoice FitLatencyBudget(const CostModel& cost, const std::function<double(double)>& completion,
                              double budget_seconds, const BudgetedWork& w) {
  auto per_job = [&](float d) {
    return cost.PredictSeconds({w.candidates, w.horizon, KeptCount(w.tokens, d), w.history_frames});
  };
  auto seconds = [&](float d, int n) { return completion(n * per_job(d)); };
  // CEM iterations that fit at drop ratio d, from its per-iteration time (unclamped).
  auto iterations_at = [&](float d) {
    const double per = per_job(d);
    const double queue = seconds(d, w.jobs) - w.jobs * per;
    return per > 0 ? static_cast<int>((budget_seconds - queue) / per) : w.jobs;
  };
  BudgetChoice choice;
  choice.iterations = w.jobs;
  bool fits = false;
  for (int step = 0; step <= (w.full_selector ? 0 : kBudgetMaxDropTenths) && !fits; ++step) {
    choice.drop_ratio = step / 10.0f;
    fits = seconds(choice.drop_ratio, w.jobs) <= budget_seconds;
  }
  if (!fits && !w.ranking) {
    const int n = iterations_at(choice.drop_ratio);
    if (n >= kBudgetMinIterations || w.full_selector) {
      choice.iterations = std::clamp(n, 1, w.jobs);
      fits = true;
    }
  }
  if (!fits && !w.full_selector) {
    choice.drop_ratio = 0.9f;
    if (!w.ranking) choice.iterations = std::clamp(iterations_at(choice.drop_ratio), 1, w.jobs);
  }
  return choice;
}

}  // namespace sparseplan::server
