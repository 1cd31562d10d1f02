// VitEncoder on a seeded random small bundle: output shapes, CLS attention is a probability row, results are
// bitwise independent of the thread count and of batching, other frame sizes are resized, errors name the
// frame, and the stored positional embedding is interpolated when its grid differs from the model's.
#include "core/model/vit_encoder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/io/model_bundle.h"
#include "core/io/model_presets.h"
#include "core/ops/compute_pool.h"
#include "core/ops/rng.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace sparseplan {
namespace {

using ::testing::HasSubstr;

std::string Message(const absl::Status& s) { return std::string(s.message()); }

std::vector<uint8_t> RandomPixels(int h, int w, uint64_t seed) {
  Rng rng(seed);
  std::vector<uint8_t> px(static_cast<size_t>(h) * w * 3);
  for (uint8_t& p : px) p = static_cast<uint8_t>(rng.UniformInt(256));
  return px;
}

class VitEncoderTest : public testing::Test {
 protected:
  void SetUp() override {
    bundle_ = io::MakeRandomModelBundle(io::SmallConfig(), 17);
    auto enc = VitEncoder::Create(bundle_->config.encoder, bundle_->weights.encoder);
    ASSERT_TRUE(enc.ok()) << enc.status();
    encoder_ = std::move(*enc);
    const int S = bundle_->config.encoder.image_size;
    for (int i = 0; i < 3; ++i) pixels_.push_back(RandomPixels(S, S, 100 + i));
  }

  ImageView Frame(int i) const {
    const int S = bundle_->config.encoder.image_size;
    return {pixels_[i].data(), S, S, 3, 0};
  }

  EncoderOutput Encode(std::vector<ImageView> frames, int threads) const {
    ComputePool pool(threads);
    EncoderOutput out;
    const absl::Status st = encoder_->Encode(frames, pool, &out);
    EXPECT_TRUE(st.ok()) << st;
    return out;
  }

  std::unique_ptr<io::ModelBundle> bundle_;
  std::unique_ptr<VitEncoder> encoder_;
  std::vector<std::vector<uint8_t>> pixels_;
};

TEST_F(VitEncoderTest, OutputShapes) {
  const io::EncoderConfig& c = bundle_->config.encoder;
  const EncoderOutput out = Encode({Frame(0), Frame(1)}, 2);
  EXPECT_EQ(out.num_frames, 2);
  EXPECT_EQ(out.patch_tokens.size(), 2u * c.num_patches() * c.width);
  EXPECT_EQ(out.cls.size(), 2u * c.width);
  EXPECT_EQ(out.cls_attention.size(), 2u * c.heads * c.num_patches());
  for (float v : out.patch_tokens) ASSERT_TRUE(std::isfinite(v));
}

TEST_F(VitEncoderTest, ClsAttentionIsTheClsRowOverPatchKeys) {
  // DINO's attention map: the CLS query's softmax row with the CLS key itself left out, so each head's
  // values are probabilities summing to 1 minus the CLS self-attention (close to, but below, 1).
  const io::EncoderConfig& c = bundle_->config.encoder;
  const EncoderOutput out = Encode({Frame(0), Frame(1)}, 2);
  for (int n = 0; n < 2; ++n) {
    for (int h = 0; h < c.heads; ++h) {
      const float* row = out.cls_attention.data() + (n * c.heads + h) * c.num_patches();
      double sum = 0;
      for (int p = 0; p < c.num_patches(); ++p) {
        ASSERT_GT(row[p], 0.0f);
        sum += row[p];
      }
      EXPECT_LE(sum, 1.0 + 1e-5) << "frame " << n << " head " << h;
      EXPECT_GT(sum, 0.5) << "frame " << n << " head " << h;
    }
  }
}

TEST_F(VitEncoderTest, BitwiseIdenticalForAnyThreadCount) {
  const EncoderOutput a = Encode({Frame(0), Frame(1), Frame(2)}, 1);
  const EncoderOutput b = Encode({Frame(0), Frame(1), Frame(2)}, 3);
  EXPECT_EQ(a.patch_tokens, b.patch_tokens);
  EXPECT_EQ(a.cls, b.cls);
  EXPECT_EQ(a.cls_attention, b.cls_attention);
}

TEST_F(VitEncoderTest, BatchedFramesMatchFramesEncodedAlone) {
  const io::EncoderConfig& c = bundle_->config.encoder;
  const EncoderOutput both = Encode({Frame(0), Frame(1)}, 2);
  const size_t frame_floats = static_cast<size_t>(c.num_patches()) * c.width;
  for (int i = 0; i < 2; ++i) {
    const EncoderOutput alone = Encode({Frame(i)}, 2);
    for (size_t k = 0; k < frame_floats; ++k)
      ASSERT_NEAR(both.patch_tokens[i * frame_floats + k], alone.patch_tokens[k], 1e-5) << "frame " << i;
  }
  // Different frames give different tokens (the comparison above is not comparing constants).
  double diff = 0;
  for (size_t k = 0; k < frame_floats; ++k)
    diff += std::abs(both.patch_tokens[k] - both.patch_tokens[frame_floats + k]);
  EXPECT_GT(diff, 1.0);
}

TEST_F(VitEncoderTest, OtherFrameSizesAreResized) {
  const std::vector<uint8_t> odd = RandomPixels(48, 80, 5);
  const EncoderOutput out = Encode({ImageView{odd.data(), 48, 80, 3, 0}}, 2);
  EXPECT_EQ(out.num_frames, 1);
  EXPECT_EQ(out.patch_tokens.size(),
            static_cast<size_t>(bundle_->config.encoder.num_patches()) * bundle_->config.encoder.width);

  // A frame upsampled 2x by pixel replication is halved back exactly, so it encodes like the original.
  const int S = bundle_->config.encoder.image_size, big = 2 * S;
  std::vector<uint8_t> doubled(static_cast<size_t>(big) * big * 3);
  for (int y = 0; y < big; ++y)
    for (int x = 0; x < big; ++x)
      for (int ch = 0; ch < 3; ++ch)
        doubled[(y * big + x) * 3 + ch] = pixels_[0][((y / 2) * S + x / 2) * 3 + ch];
  const EncoderOutput a = Encode({Frame(0)}, 2);
  const EncoderOutput b = Encode({ImageView{doubled.data(), big, big, 3, 0}}, 2);
  for (size_t k = 0; k < a.patch_tokens.size(); ++k) ASSERT_NEAR(a.patch_tokens[k], b.patch_tokens[k], 1e-5);
}

TEST_F(VitEncoderTest, ErrorsNameTheFrame) {
  ComputePool pool(1);
  EncoderOutput out;
  const std::vector<ImageView> frames = {Frame(0), ImageView{nullptr, 64, 64, 3, 0}};
  const absl::Status st = encoder_->Encode(frames, pool, &out);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(st), HasSubstr("frames[1]"));
  EXPECT_THAT(Message(st), HasSubstr("no pixel data"));
}

TEST_F(VitEncoderTest, CreateRejectsAPosEmbedOfTheWrongSize) {
  io::EncoderWeights w = bundle_->weights.encoder;
  w.pos_embed.resize(w.pos_embed.size() - bundle_->config.encoder.width);
  auto enc = VitEncoder::Create(bundle_->config.encoder, w);
  EXPECT_EQ(enc.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(enc.status()), HasSubstr("encoder.pos_embed"));
}

TEST(VitEncoderPosEmbedTest, InterpolatesAStoredGridOfAnotherSize) {
  // A pos_embed whose grid part is one constant vector interpolates (bicubic weights sum to 1) to the same
  // constant at any grid, while the CLS row is copied: a g = 4 model then equals a g = G = 8 model.
  io::ModelConfig native = io::SmallConfig();
  io::ModelConfig coarse = native;
  coarse.encoder.pos_embed_grid = 4;
  auto a = io::MakeRandomModelBundle(native, 3);
  auto b = io::MakeRandomModelBundle(coarse, 3);
  b->weights.encoder = a->weights.encoder;
  const int E = native.encoder.width;
  Rng rng(4);
  std::vector<float> cls_row(E), grid_row(E);
  for (int k = 0; k < E; ++k)
    cls_row[k] = static_cast<float>(rng.Normal()), grid_row[k] = static_cast<float>(rng.Normal());
  auto fill = [&](std::vector<float>& pe, int g) {
    pe.assign(static_cast<size_t>(1 + g * g) * E, 0.0f);
    std::copy(cls_row.begin(), cls_row.end(), pe.begin());
    for (int r = 1; r <= g * g; ++r) std::copy(grid_row.begin(), grid_row.end(), pe.begin() + r * E);
  };
  fill(a->weights.encoder.pos_embed, 8);
  fill(b->weights.encoder.pos_embed, 4);
  auto ea = VitEncoder::Create(native.encoder, a->weights.encoder);
  auto eb = VitEncoder::Create(coarse.encoder, b->weights.encoder);
  ASSERT_TRUE(ea.ok() && eb.ok());
  const std::vector<uint8_t> px = RandomPixels(64, 64, 6);
  const std::vector<ImageView> frames = {{px.data(), 64, 64, 3, 0}};
  ComputePool pool(2);
  EncoderOutput oa, ob;
  ASSERT_TRUE((*ea)->Encode(frames, pool, &oa).ok());
  ASSERT_TRUE((*eb)->Encode(frames, pool, &ob).ok());
  for (size_t k = 0; k < oa.patch_tokens.size(); ++k)
    ASSERT_NEAR(oa.patch_tokens[k], ob.patch_tokens[k], 1e-4);
  for (size_t k = 0; k < oa.cls.size(); ++k) ASSERT_NEAR(oa.cls[k], ob.cls[k], 1e-4);

  // With a varying grid the two grids' encodings differ, so the equality above is not automatic.
  for (size_t k = E; k < b->weights.encoder.pos_embed.size(); ++k)
    b->weights.encoder.pos_embed[k] += 0.5f * (k % 7);
  auto ec = VitEncoder::Create(coarse.encoder, b->weights.encoder);
  ASSERT_TRUE(ec.ok());
  EncoderOutput oc;
  ASSERT_TRUE((*ec)->Encode(frames, pool, &oc).ok());
  double diff = 0;
  for (size_t k = 0; k < oa.patch_tokens.size(); ++k)
    diff += std::abs(oa.patch_tokens[k] - oc.patch_tokens[k]);
  EXPECT_GT(diff, 1.0);
}

TEST(VitEncoderVariantTest, Dinov2LayerScaleChangesTheOutput) {
  // dinov2 scales each residual branch by ls1/ls2; with all-ones gammas it equals dino_v1.
  io::ModelConfig v1 = io::SmallConfig();
  io::ModelConfig v2 = v1;
  v2.encoder.variant = io::EncoderVariant::kDinoV2;
  auto a = io::MakeRandomModelBundle(v1, 8);
  io::EncoderWeights w = a->weights.encoder;  // dino_v1 weights carry ls = 1
  const std::vector<uint8_t> px = RandomPixels(64, 64, 9);
  const std::vector<ImageView> frames = {{px.data(), 64, 64, 3, 0}};
  ComputePool pool(2);
  auto encode = [&](const io::EncoderConfig& c, const io::EncoderWeights& weights) {
    auto enc = VitEncoder::Create(c, weights);
    EXPECT_TRUE(enc.ok());
    EncoderOutput out;
    EXPECT_TRUE((*enc)->Encode(frames, pool, &out).ok());
    return out.patch_tokens;
  };
  const std::vector<float> ref = encode(v1.encoder, w);
  const std::vector<float> ones = encode(v2.encoder, w);
  for (size_t k = 0; k < ref.size(); ++k) ASSERT_NEAR(ref[k], ones[k], 1e-5);
  for (auto& blk : w.blocks) std::fill(blk.ls2.begin(), blk.ls2.end(), 0.25f);
  const std::vector<float> scaled = encode(v2.encoder, w);
  double diff = 0;
  for (size_t k = 0; k < ref.size(); ++k) diff += std::abs(ref[k] - scaled[k]);
  EXPECT_GT(diff, 1.0);
}

}  // namespace
}  // namespace sparseplan
