#include "tests/server/request_builders.h"

#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "grpc/health/v1/health.grpc.pb.h"

namespace sparseplan::testing {
namespace {

// (height, width) RGB: a gradient shifted by the seed with a bright square whose place depends on it.
cv::Mat Frame(int seed, int width, int height) {
  cv::Mat rgb(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      cv::Vec3b& p = rgb.at<cv::Vec3b>(y, x);
      p[0] = static_cast<uint8_t>((x * 4 + seed * 13) & 255);
      p[1] = static_cast<uint8_t>((y * 4 + seed * 7) & 255);
      p[2] = static_cast<uint8_t>((x + y + seed * 29) & 255);
    }
  }
  const int side = std::max(1, std::min(width, height) / 4);
  const int x0 = (seed * 5) % std::max(1, width - side), y0 = (seed * 3) % std::max(1, height - side);
  cv::rectangle(rgb, cv::Rect(x0, y0, side, side), cv::Scalar(250, 250, 250), cv::FILLED);
  return rgb;
}

// A reproducible value in [-0.9, 0.9] (splitmix-style hash of seed and index).
float Pseudo(uint64_t seed, uint64_t i) {
  uint64_t z = seed * 0x9E3779B97F4A7C15ull + i * 0xBF58476D1CE4E5B9ull + 1;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<float>((static_cast<double>(z >> 11) / 9007199254740992.0) * 1.8 - 0.9);
}

void AddProprio(int seed, google::protobuf::RepeatedField<float>* out) {
  for (int i = 0; i < kProprioDim; ++i) out->Add(Pseudo(seed + 1000, i));
}

}  // namespace

v1::Image RawImage(int seed, int width, int height) {
  const cv::Mat rgb = Frame(seed, width, height);
  v1::Image image;
  v1::RawImage* raw = image.mutable_raw();
  raw->set_width(width);
  raw->set_height(height);
  raw->set_channels(3);
  raw->set_data(std::string(reinterpret_cast<const char*>(rgb.data), rgb.total() * rgb.elemSize()));
  return image;
}

v1::Image PngImage(int seed, int width, int height) {
  cv::Mat bgr;
  cv::cvtColor(Frame(seed, width, height), bgr, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> png;
  cv::imencode(".png", bgr, png);
  v1::Image image;
  image.set_encoded(std::string(png.begin(), png.end()));
  return image;
}

v1::FloatArray MakeActions(int64_t rows, uint64_t seed) {
  v1::FloatArray a;
  a.add_shape(rows);
  a.add_shape(kActionDim);
  for (int64_t i = 0; i < rows * kActionDim; ++i) a.add_values(Pseudo(seed, i));
  return a;
}

v1::FloatArray MakeCandidates(int K, int H, uint64_t seed) {
  v1::FloatArray a;
  a.add_shape(K);
  a.add_shape(static_cast<int64_t>(H) * kFrameskip);
  a.add_shape(kActionDim);
  for (int64_t i = 0; i < static_cast<int64_t>(K) * H * kFrameskip * kActionDim; ++i)
    a.add_values(Pseudo(seed, i));
  return a;
}

v1::Observation MakeObservation(int64_t timestep, int seed) {
  v1::Observation o;
  *o.mutable_image() = RawImage(seed);
  AddProprio(seed, o.mutable_proprio());
  o.set_timestep(timestep);
  return o;
}

v1::Goal MakeGoal(int seed) {
  v1::Goal g;
  *g.mutable_image() = PngImage(seed);
  AddProprio(seed, g.mutable_proprio());
  return g;
}

v1::History MakeHistory(int frames, int64_t first_timestep, int seed) {
  v1::History h;
  for (int i = 0; i < frames; ++i) {
    *h.add_observations() = MakeObservation(first_timestep + static_cast<int64_t>(i) * kFrameskip, seed + i);
  }
  if (frames > 1)
    *h.mutable_executed_actions() = MakeActions(static_cast<int64_t>(frames - 1) * kFrameskip, seed);
  return h;
}

v1::RankRequest MakeRankRequest(int K, int H) {
  v1::RankRequest r;
  *r.mutable_history() = MakeHistory(kNumHist);
  *r.mutable_goal() = MakeGoal(99);
  *r.mutable_candidates() = MakeCandidates(K, H, 7);
  r.mutable_settings()->set_seed(3);
  return r;
}

v1::PlanRequest MakePlanRequest(int samples, int iterations, int horizon) {
  v1::PlanRequest r;
  *r.mutable_history() = MakeHistory(kNumHist);
  *r.mutable_goal() = MakeGoal(99);
  v1::CemSettings* cem = r.mutable_settings()->mutable_cem();
  cem->set_samples(samples);
  cem->set_topk(std::max(1, samples / 4));
  cem->set_iterations(iterations);
  cem->set_horizon(horizon);
  r.mutable_settings()->set_seed(5);
  return r;
}

v1::OpenSession MakeOpenSession(const std::string& session_id, int samples, int iterations, int horizon) {
  v1::OpenSession o;
  o.set_session_id(session_id);
  *o.mutable_goal() = MakeGoal(99);
  v1::CemSettings* cem = o.mutable_settings()->mutable_cem();
  cem->set_samples(samples);
  cem->set_topk(std::max(1, samples / 4));
  cem->set_iterations(iterations);
  cem->set_horizon(horizon);
  o.mutable_settings()->set_seed(11);
  return o;
}

v1::StreamRequest MakeStreamObservation(int64_t timestep, int64_t executed_rows, int seed) {
  v1::StreamRequest r;
  v1::StreamObservation* o = r.mutable_observation();
  *o->mutable_observation() = MakeObservation(timestep, seed);
  if (executed_rows > 0) *o->mutable_executed_actions() = MakeActions(executed_rows, timestep + 17);
  return r;
}

std::shared_ptr<grpc::Channel> Connect(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

void SetTimeout(grpc::ClientContext& context, int64_t ms) {
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(ms));
}

std::string HealthCheck(const std::shared_ptr<grpc::Channel>& channel, const std::string& service,
                        int64_t timeout_ms) {
  auto stub = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext context;
  SetTimeout(context, timeout_ms);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status st = stub->Check(&context, request, &response);
  if (!st.ok()) return "rpc error " + std::to_string(st.error_code());
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status());
}

std::string Trailer(const grpc::ClientContext& context, const std::string& key) {
  const auto& md = context.GetServerTrailingMetadata();
  auto it = md.find(key);
  return it == md.end() ? "" : std::string(it->second.data(), it->second.size());
}

}  // namespace sparseplan::testing
