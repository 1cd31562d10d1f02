// Request builders and client helpers shared by the server integration tests. The shapes match the
// server's embedded default model (io::SmallConfig): 64 px frames, num_hist 3, frameskip 5, 2-d
// actions in [-1, 1], 4-d proprio.
#ifndef SPARSEPLAN_TESTS_SERVER_REQUEST_BUILDERS_H_
#define SPARSEPLAN_TESTS_SERVER_REQUEST_BUILDERS_H_

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "sparseplan/v1/models.grpc.pb.h"
#include "sparseplan/v1/planner.grpc.pb.h"

namespace sparseplan::testing {

inline constexpr int kImageSize = 64;
inline constexpr int kNumHist = 3;
inline constexpr int kFrameskip = 5;
inline constexpr int kActionDim = 2;
inline constexpr int kProprioDim = 4;

// Deterministic synthetic frames (a seeded gradient with a square), raw RGB or PNG (cv::imencode).
v1::Image RawImage(int seed, int width = kImageSize, int height = kImageSize);
v1::Image PngImage(int seed, int width = kImageSize, int height = kImageSize);

// (rows, kActionDim) raw actions in [-0.9, 0.9].
v1::FloatArray MakeActions(int64_t rows, uint64_t seed);
// (K, H * kFrameskip, kActionDim) raw candidates in [-0.9, 0.9].
v1::FloatArray MakeCandidates(int K, int H, uint64_t seed);

v1::Observation MakeObservation(int64_t timestep, int seed);
v1::Goal MakeGoal(int seed);
// `frames` observations kFrameskip steps apart starting at `first_timestep`, with the actions between.
v1::History MakeHistory(int frames, int64_t first_timestep = 0, int seed = 1);

// Small, fast, valid requests (K candidates of H steps; a CEM of `samples` x `iterations`).
v1::RankRequest MakeRankRequest(int K = 8, int H = 2);
v1::PlanRequest MakePlanRequest(int samples = 16, int iterations = 2, int horizon = 2);
v1::OpenSession MakeOpenSession(const std::string& session_id, int samples = 16, int iterations = 2,
                                int horizon = 2);
v1::StreamRequest MakeStreamObservation(int64_t timestep, int64_t executed_rows, int seed);

// Plaintext channel to host:port.
std::shared_ptr<grpc::Channel> Connect(const std::string& address);
// Sets a deadline `ms` from now.
void SetTimeout(grpc::ClientContext& context, int64_t ms);
// grpc.health.v1.Health/Check for `service` ("" = the whole server): "SERVING", "NOT_SERVING", or the
// RPC's error code name.
std::string HealthCheck(const std::shared_ptr<grpc::Channel>& channel, const std::string& service = "",
                        int64_t timeout_ms = 5000);
// The value of a trailing metadata entry ("" when absent).
std::string Trailer(const grpc::ClientContext& context, const std::string& key);

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_SERVER_REQUEST_BUILDERS_H_
