#include "server/frame_encoding.h"

#include "core/ops/compute_pool.h"

namespace sparseplan::server {
absl::StatusOr<std::vector<EncodedFrame>> EncodeFrames(const WorldModel& model, const DecodeLimits& limits,
                                                       const std::vector<FrameInput>& inputs,
                                                       const CallContext& call, TimingsAcc* timings,
                                                       std::vector<DecodedImage>* images) {
  const io::ModelConfig& c = model.config();
  auto t0 = Clock::now();
  std::vector<DecodedImage> decoded;
  std::vector<EncodedFrame> frames(inputs.size());
  for (size_t i = 0; i < inputs.size(); ++i) {
    auto img = DecodeImage(*inputs[i].image, c.encoder.image_size, limits, inputs[i].field + ".image");
    if (!img.ok()) return img.status();
    decoded.push_back(std::move(*img));
    auto p = DecodeProprio(model, *inputs[i].proprio, inputs[i].field + ".proprio");
    if (!p.ok()) return p.status();
    frames[i].proprio = std::move(*p);
  }
  timings->decode += SecondsSince(t0);
  // Everything is validated; the encoder is the first real compute.
  if (absl::Status st = CheckCallLive(call, "encoding"); !st.ok()) return st;
  t0 = Clock::now();
  std::vector<ImageView> views;
  for (const DecodedImage& d : decoded) views.push_back({d.pixels.data(), d.size, d.size, 3, 0});
  EncoderOutput out;
  // Encoding runs on the request's own thread (a one-thread pool runs inline), so frames of different
  // requests encode concurrently instead of queueing behind each other and the batcher on the shared pool.
  ComputePool inline_pool(1);
  if (absl::Status st = model.encoder().Encode(views, inline_pool, &out); !st.ok()) return st;
  // The visual tokens the model runs on: P patch tokens, or the CLS token of a CLS-token model.
  const int P = c.num_patches(), T = c.predictor_tokens(), E = c.encoder.width, heads = c.encoder.heads;
  for (size_t i = 0; i < frames.size(); ++i) {
    const float* visual = model.PredictorVisual(out, static_cast<int>(i));
    frames[i].visual.assign(visual, visual + static_cast<size_t>(T) * E);
    frames[i].cls_attention.assign(P, 0.0f);
    for (int h = 0; h < heads; ++h)
      for (int p = 0; p < P; ++p)
        frames[i].cls_attention[p] += out.cls_attention[(i * heads + h) * P + p] / heads;
  }
  timings->encode += SecondsSince(t0);
  if (images != nullptr) *images = std::move(decoded);
  return frames;
}

}  // namespace sparseplan::server
