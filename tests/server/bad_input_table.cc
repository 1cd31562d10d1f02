#include "tests/server/bad_input_table.h"

#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <string>

namespace sparseplan::testing {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// CRC-32 (the PNG chunk checksum), so a hand-made header is well formed.
uint32_t Crc32(const std::string& data) {
  uint32_t crc = 0xffffffffu;
  for (unsigned char c : data) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

std::string Be32(uint32_t v) {
  return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
                     static_cast<char>(v)};
}

// A PNG that announces a huge canvas and carries almost no data (a decompression-bomb header).
std::string HugePngHeader(uint32_t side) {
  std::string ihdr = "IHDR" + Be32(side) + Be32(side) + std::string{8, 2, 0, 0, 0};
  std::string png = "\x89PNG\r\n\x1a\n";
  png += Be32(13) + ihdr + Be32(Crc32(ihdr));
  const std::string idat = std::string("IDAT") + std::string("\x78\x9c\x03\x00\x00\x00\x00\x01", 8);
  png += Be32(8) + idat + Be32(Crc32(idat));
  return png;
}

v1::Observation& Obs(Inputs& in, int i) { return *in.rank.mutable_history()->mutable_observations(i); }
v1::FloatArray& Candidates(Inputs& in) { return *in.rank.mutable_candidates(); }
v1::CemSettings& Cem(Inputs& in) { return *in.plan.mutable_settings()->mutable_cem(); }
v1::StreamObservation& StreamObs(Inputs& in, int i) { return *in.stream[i].mutable_observation(); }

}  // namespace

std::vector<Row> BadInputRows() {
  return {
      // ---- images ----
      {"RankGoalImageMissing", Rpc::kRank, [](Inputs& in) { in.rank.mutable_goal()->clear_image(); },
       Code::INVALID_ARGUMENT, "goal.image: missing"},
      {"RankObservationImageMissing", Rpc::kRank, [](Inputs& in) { Obs(in, 1).clear_image(); },
       Code::INVALID_ARGUMENT, "history.observations[1].image: missing"},
      {"RankUndecodableBytes", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_goal()->mutable_image()->set_encoded("definitely not a PNG"); },
       Code::INVALID_ARGUMENT, "goal.image.encoded: not a decodable PNG or JPEG"},
      {"RankTruncatedPng", Rpc::kRank,
       [](Inputs& in) {
         std::string png = PngImage(1).encoded();
         in.rank.mutable_goal()->mutable_image()->set_encoded(png.substr(0, png.size() / 3));
       },
       Code::INVALID_ARGUMENT, "goal.image.encoded: not a decodable"},
      {"RankEmptyEncoded", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_goal()->mutable_image()->set_encoded(""); }, Code::INVALID_ARGUMENT,
       "goal.image.encoded: empty"},
      {"RankOtherImageFormat", Rpc::kRank,
       [](Inputs& in) {
         std::vector<uint8_t> bmp;
         cv::imencode(".bmp", cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)), bmp);
         in.rank.mutable_goal()->mutable_image()->set_encoded(std::string(bmp.begin(), bmp.end()));
       },
       Code::INVALID_ARGUMENT, "goal.image.encoded: not a decodable PNG or JPEG"},
      {"RankRawSizeMismatch", Rpc::kRank,
       [](Inputs& in) { Obs(in, 0).mutable_image()->mutable_raw()->mutable_data()->resize(100); },
       Code::INVALID_ARGUMENT, "history.observations[0].image.raw.data: 100 bytes"},
      {"RankRawChannels4", Rpc::kRank,
       [](Inputs& in) { Obs(in, 0).mutable_image()->mutable_raw()->set_channels(4); }, Code::INVALID_ARGUMENT,
       "history.observations[0].image.raw.channels: must be 3, got 4"},
      {"RankRawOversizeSide", Rpc::kRank,
       [](Inputs& in) { Obs(in, 2).mutable_image()->mutable_raw()->set_width(5000); }, Code::INVALID_ARGUMENT,
       "history.observations[2].image.raw: size 5000x64 outside 1..4096"},
      {"RankRawZeroHeight", Rpc::kRank,
       [](Inputs& in) { Obs(in, 2).mutable_image()->mutable_raw()->set_height(0); }, Code::INVALID_ARGUMENT,
       "history.observations[2].image.raw: size 64x0"},
      {"RankEncodedOversizeSide", Rpc::kRank,
       [](Inputs& in) { *in.rank.mutable_goal()->mutable_image() = PngImage(1, 4100, 2); },
       Code::INVALID_ARGUMENT, "goal.image.encoded: 4100x2 exceeds the limit of 4096 px a side"},
      {"RankDecompressionBombHeader", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_goal()->mutable_image()->set_encoded(HugePngHeader(30000)); },
       Code::INVALID_ARGUMENT, "goal.image.encoded: 30000x30000 exceeds the limit"},
      // ---- proprio ----
      {"RankProprioWrongLength", Rpc::kRank, [](Inputs& in) { Obs(in, 2).mutable_proprio()->RemoveLast(); },
       Code::INVALID_ARGUMENT, "history.observations[2].proprio: 3 values, the model needs 4"},
      {"RankProprioNaN", Rpc::kRank, [](Inputs& in) { Obs(in, 0).set_proprio(1, kNaN); },
       Code::INVALID_ARGUMENT, "history.observations[0].proprio[1]: not finite"},
      {"RankGoalProprioInf", Rpc::kRank, [](Inputs& in) { in.rank.mutable_goal()->set_proprio(0, -kInf); },
       Code::INVALID_ARGUMENT, "goal.proprio[0]: not finite"},
      // ---- candidates ----
      {"RankCandidatesMissing", Rpc::kRank, [](Inputs& in) { in.rank.clear_candidates(); },
       Code::INVALID_ARGUMENT, "candidates.shape: rank 0, expected 3"},
      {"RankCandidatesWrongRank", Rpc::kRank,
       [](Inputs& in) {
         Candidates(in).clear_shape();
         Candidates(in).add_shape(4);
         Candidates(in).add_shape(10);
       },
       Code::INVALID_ARGUMENT, "candidates.shape: rank 2, expected 3"},
      {"RankCandidatesValuesShort", Rpc::kRank,
       [](Inputs& in) { Candidates(in).mutable_values()->RemoveLast(); }, Code::INVALID_ARGUMENT,
       "candidates.values: 39 values, shape needs 40"},
      {"RankCandidatesNotMultipleOfFrameskip", Rpc::kRank,
       [](Inputs& in) {
         Candidates(in) = MakeCandidates(2, 1, 1);
         Candidates(in).set_shape(1, 4);
         Candidates(in).mutable_values()->Truncate(16);
       },
       Code::INVALID_ARGUMENT, "candidates.shape[1]: 4 actions per chunk must be a multiple of frameskip 5"},
      {"RankCandidatesWrongActionDim", Rpc::kRank,
       [](Inputs& in) {
         Candidates(in).set_shape(0, 2);
         Candidates(in).set_shape(2, 4);
       },
       Code::INVALID_ARGUMENT, "candidates.shape[2]: 4, the model's action_dim is 2"},
      {"RankCandidatesNegativeDim", Rpc::kRank, [](Inputs& in) { Candidates(in).set_shape(0, -4); },
       Code::INVALID_ARGUMENT, "candidates.shape[0]: -4 outside"},
      {"RankCandidatesNaN", Rpc::kRank, [](Inputs& in) { Candidates(in).set_values(3, kNaN); },
       Code::INVALID_ARGUMENT, "candidates.values[3]: not finite"},
      {"RankCandidatesOutOfActionBounds", Rpc::kRank, [](Inputs& in) { Candidates(in).set_values(5, 1.5f); },
       Code::INVALID_ARGUMENT, "candidates: action 2 dim 1 = 1.5 outside [-1, 1]"},
      {"RankTooManyCandidates", Rpc::kRank, [](Inputs& in) { Candidates(in) = MakeCandidates(1025, 1, 2); },
       Code::INVALID_ARGUMENT, "candidates.shape[0]: 1025 candidates exceeds the limit of 1024"},
      {"RankCandidatesTooLong", Rpc::kRank, [](Inputs& in) { Candidates(in) = MakeCandidates(1, 65, 2); },
       Code::INVALID_ARGUMENT,
       "candidates.shape[1]: 325 actions per chunk must be a multiple of frameskip 5 and at most 320"},
      // ---- history ----
      {"RankHistoryTooLong", Rpc::kRank, [](Inputs& in) { *in.rank.mutable_history() = MakeHistory(4); },
       Code::INVALID_ARGUMENT, "history.observations: 4 observations, the model takes 1..3"},
      {"RankHistoryEmpty", Rpc::kRank, [](Inputs& in) { in.rank.clear_history(); }, Code::INVALID_ARGUMENT,
       "history.observations: 0 observations"},
      {"RankHistoryNonIncreasingTimesteps", Rpc::kRank, [](Inputs& in) { Obs(in, 2).set_timestep(5); },
       Code::INVALID_ARGUMENT,
       "history.observations[2].timestep: 5 after 5: frames must be frameskip (5) steps apart"},
      // The same spacing rule as a Stream's open.history: 0, 5, 7 is refused, not planned with.
      {"RankHistoryNotFrameskipApart", Rpc::kRank, [](Inputs& in) { Obs(in, 2).set_timestep(7); },
       Code::INVALID_ARGUMENT,
       "history.observations[2].timestep: 7 after 5: frames must be frameskip (5) steps apart"},
      {"PlanHistoryNotFrameskipApart", Rpc::kPlan,
       [](Inputs& in) { in.plan.mutable_history()->mutable_observations(1)->set_timestep(9); },
       Code::INVALID_ARGUMENT,
       "history.observations[1].timestep: 9 after 0: frames must be frameskip (5) steps apart"},
      // ---- values that would overflow the cost ----
      {"RankGoalProprioHuge", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_goal()->mutable_proprio()->Set(0, 1e38f); }, Code::INVALID_ARGUMENT,
       "goal.proprio[0]: 1e+38 is"},
      {"RankHistoryProprioHuge", Rpc::kRank, [](Inputs& in) { Obs(in, 1).mutable_proprio()->Set(1, -3e30f); },
       Code::INVALID_ARGUMENT, "history.observations[1].proprio[1]: -3e+30 is"},
      // ---- echoed values are bounded ----
      {"RankModelNameTenKilobytes", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_model()->set_name(std::string(10240, 'm')); }, Code::NOT_FOUND,
       "model.name: no model 'mmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmmm'... (10240 "
       "bytes) is loaded"},
      {"RankSelectorTenKilobytes", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_settings()->set_selector(std::string(10240, 's')); },
       Code::INVALID_ARGUMENT, "'... (10240 bytes) (expected full, random, fixed, lhs or attention)"},
      {"StreamOpenModelNameTenKilobytes", Rpc::kStream,
       [](Inputs& in) { in.open().mutable_model()->set_name(std::string(10240, 'm')); }, Code::NOT_FOUND,
       "(10240 bytes) is loaded"},
      // ---- bounded work ----
      {"PlanWorkOverTheLimit", Rpc::kPlan,
       [](Inputs& in) {
         Cem(in).set_samples(4096);
         Cem(in).set_horizon(64);
         Cem(in).set_iterations(100);
       },
       Code::RESOURCE_EXHAUSTED,
       "over this server's per-request work limit of 8.0 s (--max-request-seconds)"},
      {"StreamWorkOverTheLimit", Rpc::kStream,
       [](Inputs& in) {
         v1::CemSettings& cem = *in.open().mutable_settings()->mutable_cem();
         cem.set_samples(4096);
         cem.set_horizon(64);
         cem.set_iterations(100);
         in.open().set_chunk_size(0);
       },
       Code::RESOURCE_EXHAUSTED, "4096 candidates x horizon 64 x 100 iterations"},
      {"RankHistoryNegativeTimestep", Rpc::kRank, [](Inputs& in) { Obs(in, 0).set_timestep(-1); },
       Code::INVALID_ARGUMENT, "history.observations[0].timestep: must be >= 0"},
      {"RankExecutedActionsWrongRows", Rpc::kRank,
       [](Inputs& in) { *in.rank.mutable_history()->mutable_executed_actions() = MakeActions(9, 1); },
       Code::INVALID_ARGUMENT, "history.executed_actions.shape[0]: 9 actions, expected 10"},
      {"RankExecutedActionsMissing", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_history()->clear_executed_actions(); }, Code::INVALID_ARGUMENT,
       "history.executed_actions.shape: rank 0, expected 2"},
      {"RankExecutedActionsWrongDim", Rpc::kRank,
       [](Inputs& in) {
         v1::FloatArray& a = *in.rank.mutable_history()->mutable_executed_actions();
         a.set_shape(0, 5);
         a.set_shape(1, 4);
       },
       Code::INVALID_ARGUMENT, "history.executed_actions.shape[1]: 4, the model's action_dim is 2"},
      {"RankExecutedActionsOutOfBounds", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_history()->mutable_executed_actions()->set_values(0, -3.0f); },
       Code::INVALID_ARGUMENT, "history.executed_actions: action 0 dim 0 = -3 outside"},
      // ---- settings ----
      {"RankDropRatioOne", Rpc::kRank, [](Inputs& in) { in.rank.mutable_settings()->set_drop_ratio(1.0f); },
       Code::INVALID_ARGUMENT, "settings.drop_ratio: 1 outside [0, 1)"},
      {"RankDropRatioNegative", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_settings()->set_drop_ratio(-0.1f); }, Code::INVALID_ARGUMENT,
       "settings.drop_ratio: -0.1 outside [0, 1)"},
      {"RankDropRatioNaN", Rpc::kRank, [](Inputs& in) { in.rank.mutable_settings()->set_drop_ratio(kNaN); },
       Code::INVALID_ARGUMENT, "settings.drop_ratio: nan outside"},
      {"RankDropRatioAndLatencyBudget", Rpc::kRank,
       [](Inputs& in) {
         in.rank.mutable_settings()->set_drop_ratio(0.5f);
         in.rank.mutable_settings()->set_latency_budget_ms(50);
       },
       Code::INVALID_ARGUMENT, "settings: set drop_ratio or latency_budget_ms, not both"},
      {"RankLatencyBudgetZero", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_settings()->set_latency_budget_ms(0); }, Code::INVALID_ARGUMENT,
       "settings.latency_budget_ms: 0 outside (0, 3600000]"},
      {"RankUnknownSelector", Rpc::kRank,
       [](Inputs& in) { in.rank.mutable_settings()->set_selector("psychic"); }, Code::INVALID_ARGUMENT,
       "settings.selector: unknown 'psychic'"},
      {"RankNegativeAlpha", Rpc::kRank, [](Inputs& in) { in.rank.mutable_settings()->set_alpha(-1.0f); },
       Code::INVALID_ARGUMENT, "settings.alpha: -1 outside [0, 1e6]"},
      // ---- models ----
      {"RankUnknownModel", Rpc::kRank, [](Inputs& in) { in.rank.mutable_model()->set_name("nope"); },
       Code::NOT_FOUND, "model.name: no model 'nope' is loaded"},
      {"RankUnknownVersion", Rpc::kRank, [](Inputs& in) { in.rank.mutable_model()->set_version("42"); },
       Code::NOT_FOUND, "model.version: model 'default' has no loaded version '42'"},
      // ---- CEM (Plan) ----
      {"PlanCemSamples1", Rpc::kPlan,
       [](Inputs& in) {
         Cem(in).set_samples(1);
         Cem(in).set_topk(1);
       },
       Code::INVALID_ARGUMENT, "settings.cem.samples: 1 outside 2..4096"},
      {"PlanCemTopkAboveSamples", Rpc::kPlan, [](Inputs& in) { Cem(in).set_topk(17); },
       Code::INVALID_ARGUMENT, "settings.cem.topk: 17 outside 1..16"},
      {"PlanCemHorizon65", Rpc::kPlan, [](Inputs& in) { Cem(in).set_horizon(65); }, Code::INVALID_ARGUMENT,
       "settings.cem.horizon: 65 outside 1..64"},
      {"PlanCemHorizonNegative", Rpc::kPlan, [](Inputs& in) { Cem(in).set_horizon(-2); },
       Code::INVALID_ARGUMENT, "settings.cem.horizon: -2 outside 1..64"},
      {"PlanCemIterations101", Rpc::kPlan, [](Inputs& in) { Cem(in).set_iterations(101); },
       Code::INVALID_ARGUMENT, "settings.cem.iterations: 101 outside 1..100"},
      {"PlanCemInitSigmaNegative", Rpc::kPlan, [](Inputs& in) { Cem(in).set_init_sigma(-1.0f); },
       Code::INVALID_ARGUMENT, "settings.cem.init_sigma: -1 outside (0, 100]"},
      {"PlanCemExecuteStepsAboveHorizon", Rpc::kPlan, [](Inputs& in) { Cem(in).set_execute_steps(3); },
       Code::INVALID_ARGUMENT, "settings.cem.execute_steps: 3 outside 0..2"},
      {"PlanGoalImageMissing", Rpc::kPlan, [](Inputs& in) { in.plan.clear_goal(); }, Code::INVALID_ARGUMENT,
       "goal.image: missing"},
      {"PlanProprioNaN", Rpc::kPlan,
       [](Inputs& in) { in.plan.mutable_history()->mutable_observations(1)->set_proprio(3, kNaN); },
       Code::INVALID_ARGUMENT, "history.observations[1].proprio[3]: not finite"},
      {"PlanUnknownModel", Rpc::kPlan, [](Inputs& in) { in.plan.mutable_model()->set_name("ghost"); },
       Code::NOT_FOUND, "model.name: no model 'ghost'"},
      // ---- Stream ----
      {"StreamFirstMessageNotOpen", Rpc::kStream, [](Inputs& in) { in.stream.erase(in.stream.begin()); },
       Code::INVALID_ARGUMENT, "stream: the first message must be open"},
      {"StreamClosedBeforeOpen", Rpc::kStream, [](Inputs& in) { in.stream.clear(); }, Code::INVALID_ARGUMENT,
       "stream: closed before the open message"},
      {"StreamSecondOpen", Rpc::kStream, [](Inputs& in) { in.stream.push_back(in.stream[0]); },
       Code::INVALID_ARGUMENT, "stream: only observation messages may follow open"},
      {"StreamChunkSizeTooBig", Rpc::kStream, [](Inputs& in) { in.open().set_chunk_size(11); },
       Code::INVALID_ARGUMENT, "open.chunk_size: 11 outside 0..10"},
      {"StreamChunkSizeNegative", Rpc::kStream, [](Inputs& in) { in.open().set_chunk_size(-1); },
       Code::INVALID_ARGUMENT, "open.chunk_size: -1 outside 0..10"},
      {"StreamOpenCemHorizon65", Rpc::kStream,
       [](Inputs& in) { in.open().mutable_settings()->mutable_cem()->set_horizon(65); },
       Code::INVALID_ARGUMENT, "settings.cem.horizon: 65 outside 1..64"},
      {"StreamOpenUnknownModel", Rpc::kStream,
       [](Inputs& in) { in.open().mutable_model()->set_name("nope"); }, Code::NOT_FOUND,
       "model.name: no model 'nope'"},
      {"StreamOpenGoalImageMissing", Rpc::kStream,
       [](Inputs& in) { in.open().mutable_goal()->clear_image(); }, Code::INVALID_ARGUMENT,
       "open.goal.image: missing"},
      {"StreamOpenSessionIdTooLong", Rpc::kStream,
       [](Inputs& in) { in.open().set_session_id(std::string(129, 'x')); }, Code::INVALID_ARGUMENT,
       "open.session_id: longer than 128 bytes"},
      {"StreamOpenHistoryNotFrameskipApart", Rpc::kStream,
       [](Inputs& in) {
         *in.open().mutable_history() = MakeHistory(2);
         in.open().mutable_history()->mutable_observations(1)->set_timestep(3);
       },
       Code::INVALID_ARGUMENT,
       "open.history.observations[1].timestep: 3 after 0: frames must be frameskip (5) steps apart"},
      {"StreamOpenHistoryTooLong", Rpc::kStream,
       [](Inputs& in) { *in.open().mutable_history() = MakeHistory(4); }, Code::INVALID_ARGUMENT,
       "open.history.observations: 4 observations, the model takes 1..3"},
      {"StreamOpenHistoryExecutedActionsWrongRows", Rpc::kStream,
       [](Inputs& in) {
         *in.open().mutable_history() = MakeHistory(2);
         *in.open().mutable_history()->mutable_executed_actions() = MakeActions(4, 1);
       },
       Code::INVALID_ARGUMENT, "open.history.executed_actions.shape[0]: 4 actions, expected 5"},
      {"StreamObservationTimestepNotIncreasing", Rpc::kStream,
       [](Inputs& in) { in.stream.push_back(MakeStreamObservation(0, 0, 1)); }, Code::INVALID_ARGUMENT,
       "observation.timestep: 0 is not after the session's last observation (0)"},
      {"StreamObservationNegativeTimestep", Rpc::kStream,
       [](Inputs& in) { StreamObs(in, 1).mutable_observation()->set_timestep(-5); }, Code::INVALID_ARGUMENT,
       "observation.timestep: must be >= 0"},
      {"StreamObservationLatencyBudgetZero", Rpc::kStream,
       [](Inputs& in) { StreamObs(in, 1).set_latency_budget_ms(0); }, Code::INVALID_ARGUMENT,
       "observation.latency_budget_ms: 0 outside (0, 3600000]"},
      {"StreamObservationLatencyBudgetNaN", Rpc::kStream,
       [](Inputs& in) { StreamObs(in, 1).set_latency_budget_ms(kNaN); }, Code::INVALID_ARGUMENT,
       "observation.latency_budget_ms: nan outside (0, 3600000]"},
      {"StreamObservationImageMissing", Rpc::kStream,
       [](Inputs& in) { StreamObs(in, 1).mutable_observation()->clear_image(); }, Code::INVALID_ARGUMENT,
       "observation.image: missing"},
      {"StreamObservationTooManyExecutedActions", Rpc::kStream,
       [](Inputs& in) { in.stream.push_back(MakeStreamObservation(5, 6, 5)); }, Code::INVALID_ARGUMENT,
       "observation.executed_actions: 6 actions but only 5 timesteps passed"},
      {"StreamObservationExecutedActionsNaN", Rpc::kStream,
       [](Inputs& in) {
         in.stream.push_back(MakeStreamObservation(5, 5, 5));
         StreamObs(in, 2).mutable_executed_actions()->set_values(2, kNaN);
       },
       Code::INVALID_ARGUMENT, "observation.executed_actions.values[2]: not finite"},
      {"StreamObservationCandidatesBadShape", Rpc::kStream,
       [](Inputs& in) {
         *StreamObs(in, 1).mutable_candidates() = MakeCandidates(2, 1, 3);
         StreamObs(in, 1).mutable_candidates()->set_shape(1, 3);
         StreamObs(in, 1).mutable_candidates()->mutable_values()->Truncate(12);
       },
       Code::INVALID_ARGUMENT, "candidates.shape[1]: 3 actions per chunk must be a multiple of frameskip"},
      // Real-time chunking: the queued actions are the plan's first rows, so they must leave it a row.
      {"StreamObservationQueuedActionsFillThePlan", Rpc::kStream,
       [](Inputs& in) { *StreamObs(in, 1).mutable_queued_actions() = MakeActions(10, 3); },
       Code::INVALID_ARGUMENT,
       "observation.queued_actions.shape[0]: 10 actions, but the plan has 10 rows (horizon 2 x frameskip 5); "
       "at "
       "most 9 can be queued"},
      {"StreamObservationQueuedActionsWrongDim", Rpc::kStream,
       [](Inputs& in) {
         v1::FloatArray& q = *StreamObs(in, 1).mutable_queued_actions();
         q = MakeActions(2, 3);
         q.set_shape(0, 1);
         q.set_shape(1, 4);
       },
       Code::INVALID_ARGUMENT, "observation.queued_actions.shape[1]: 4, the model's action_dim is 2"},
      {"StreamObservationQueuedActionsOutOfBounds", Rpc::kStream,
       [](Inputs& in) {
         *StreamObs(in, 1).mutable_queued_actions() = MakeActions(3, 3);
         StreamObs(in, 1).mutable_queued_actions()->set_values(0, -3.0f);
       },
       Code::INVALID_ARGUMENT, "observation.queued_actions: action 0 dim 0 = -3 outside"},
      {"StreamObservationQueuedActionsNaN", Rpc::kStream,
       [](Inputs& in) {
         *StreamObs(in, 1).mutable_queued_actions() = MakeActions(3, 3);
         StreamObs(in, 1).mutable_queued_actions()->set_values(5, kNaN);
       },
       Code::INVALID_ARGUMENT, "observation.queued_actions.values[5]: not finite"},
      {"StreamObservationQueuedActionsWithCandidates", Rpc::kStream,
       [](Inputs& in) {
         *StreamObs(in, 1).mutable_candidates() = MakeCandidates(2, 1, 3);
         *StreamObs(in, 1).mutable_queued_actions() = MakeActions(3, 3);
       },
       Code::INVALID_ARGUMENT, "observation.queued_actions: not with candidates"},
  };
}

}  // namespace sparseplan::testing
