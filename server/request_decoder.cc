#include "server/request_decoder.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/model/embedders.h"
#include "server/error_text.h"

namespace sparseplan::server {

bool ReadEncodedImageSize(const std::string& bytes, int* width, int* height) {
  const auto* b = reinterpret_cast<const unsigned char*>(bytes.data());
  const size_t n = bytes.size();
  auto be16 = [&](size_t i) { return (static_cast<uint32_t>(b[i]) << 8) | b[i + 1]; };
  auto be32 = [&](size_t i) { return (be16(i) << 16) | be16(i + 2); };
  static constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (n >= 24 && std::equal(kPng, kPng + 8, b)) {
    // The first chunk must be IHDR: length, "IHDR", width, height (big-endian).
    if (std::string_view(bytes.data() + 12, 4) != "IHDR") return false;
    const uint32_t w = be32(16), h = be32(20);
    if (w == 0 || h == 0 || w > (1u << 30) || h > (1u << 30)) return false;
    *width = static_cast<int>(w);
    *height = static_cast<int>(h);
    return true;
  }
  if (n >= 4 && b[0] == 0xff && b[1] == 0xd8) {
    // Walk the JPEG segments up to the first start-of-frame marker, which holds the size.
    size_t i = 2;
    while (i + 4 <= n) {
      if (b[i] != 0xff) return false;
      const unsigned char marker = b[i + 1];
      if (marker == 0xff) {  // fill byte
        ++i;
        continue;
      }
      if (marker == 0x01 || (marker >= 0xd0 && marker <= 0xd7)) {  // no length
        i += 2;
        continue;
      }
      if (marker == 0xd9 || marker == 0xda) return false;  // end of image / scan before any frame
      const size_t length = be16(i + 2);
      if (length < 2) return false;
      const bool sof = marker >= 0xc0 && marker <= 0xcf && marker != 0xc4 && marker != 0xc8 && marker != 0xcc;
      if (sof) {
        if (length < 7 || i + 9 > n) return false;
        const uint32_t h = be16(i + 5), w = be16(i + 7);
        if (w == 0 || h == 0) return false;
        *width = static_cast<int>(w);
        *height = static_cast<int>(h);
        return true;
      }
      i += 2 + length;
    }
  }
  return false;
}

absl::StatusOr<DecodedImage> DecodeImage(const v1::Image& image, int image_size, const DecodeLimits& limits,
                                         const std::string& field) {
  cv::Mat rgb;
  switch (image.pixels_case()) {
    case v1::Image::kEncoded: {
      const std::string& bytes = image.encoded();
      if (bytes.empty()) return absl::InvalidArgumentError(field + ".encoded: empty");
      if (static_cast<int64_t>(bytes.size()) > limits.max_image_bytes) {
        return absl::InvalidArgumentError(absl::StrCat(
            field, ".encoded: ", bytes.size(), " bytes exceeds the limit of ", limits.max_image_bytes));
      }
      // Read the header size before decoding so a small file cannot claim a huge canvas (a
      // decompression bomb allocates and fills it). Only PNG and JPEG reach a decoder at all.
      int width = 0, height = 0;
      if (!ReadEncodedImageSize(bytes, &width, &height)) {
        return absl::InvalidArgumentError(field + ".encoded: not a decodable PNG or JPEG image");
      }
      if (width > limits.max_image_side || height > limits.max_image_side) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".encoded: ", width, "x", height,
                                                       " exceeds the limit of ", limits.max_image_side,
                                                       " px a side"));
      }
      cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
      cv::Mat bgr;
      try {
        bgr = cv::imdecode(buf, cv::IMREAD_COLOR);
      } catch (const cv::Exception&) {
        bgr.release();
      }
      if (bgr.empty())
        return absl::InvalidArgumentError(field + ".encoded: not a decodable PNG or JPEG image");
      if (bgr.cols > limits.max_image_side || bgr.rows > limits.max_image_side) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".encoded: ", bgr.cols, "x", bgr.rows,
                                                       " exceeds the limit of ", limits.max_image_side,
                                                       " px a side"));
      }
      cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
      break;
    }
    case v1::Image::kRaw: {
      const v1::RawImage& raw = image.raw();
      if (raw.channels() != 3) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".raw.channels: must be 3, got ", raw.channels()));
      }
      if (raw.width() <= 0 || raw.height() <= 0 || raw.width() > limits.max_image_side ||
          raw.height() > limits.max_image_side) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".raw: size ", raw.width(), "x", raw.height(),
                                                       " outside 1..", limits.max_image_side));
      }
      const int64_t expected = static_cast<int64_t>(raw.width()) * raw.height() * 3;
      if (expected > limits.max_image_bytes) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".raw: ", raw.width(), "x", raw.height(),
                                                       "x3 = ", expected, " bytes exceeds the limit of ",
                                                       limits.max_image_bytes));
      }
      if (static_cast<int64_t>(raw.data().size()) != expected) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".raw.data: ", raw.data().size(), " bytes, ",
                                                       raw.width(), "x", raw.height(), "x3 needs ",
                                                       expected));
      }
      rgb = cv::Mat(raw.height(), raw.width(), CV_8UC3, const_cast<char*>(raw.data().data())).clone();
      break;
    }
    default:
      return absl::InvalidArgumentError(field + ": missing (set encoded or raw)");
  }
  DecodedImage out;
  out.size = image_size;
  cv::Mat resized;
  if (rgb.cols == image_size && rgb.rows == image_size) {
    resized = rgb;
  } else {
    const bool shrink = rgb.cols > image_size || rgb.rows > image_size;
    cv::resize(rgb, resized, cv::Size(image_size, image_size), 0, 0,
               shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  if (!resized.isContinuous()) resized = resized.clone();
  out.pixels.assign(resized.data, resized.data + static_cast<size_t>(image_size) * image_size * 3);
  return out;
}

absl::StatusOr<std::vector<float>> DecodeProprio(const WorldModel& model,
                                                 const google::protobuf::RepeatedField<float>& raw,
                                                 const std::string& field) {
  const int dim = model.proprio_dim();
  if (raw.size() != dim) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": ", raw.size(), " values, the model needs ", dim));
  }
  for (int i = 0; i < dim; ++i) {
    if (!std::isfinite(raw[i]))
      return absl::InvalidArgumentError(absl::StrCat(field, "[", i, "]: not finite"));
  }
  std::vector<float> out(dim);
  NormalizeVectors(model.config().proprio, raw.data(), dim, out.data());
  // Far outside anything a model was trained on, and the bound that keeps the squared proprio cost
  // finite in float: a larger value would return costs of inf.
  const io::VectorInputConfig& n = model.config().proprio;
  for (int i = 0; i < dim; ++i) {
    if (!(std::abs(out[i]) <= kMaxNormalizedProprio)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s[%d]: %g is %.3g standard deviations from the model's mean (%g); at most %g are accepted", field,
          i, raw[i], std::abs(out[i]), n.mean.empty() ? 0.0f : n.mean[i], kMaxNormalizedProprio));
    }
  }
  return out;
}

absl::Status CheckFloatArray(const v1::FloatArray& array, int rank, const std::string& field) {
  if (array.shape_size() != rank) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".shape: rank ", array.shape_size(), ", expected ", rank));
  }
  int64_t n = 1;
  for (int i = 0; i < rank; ++i) {
    const int64_t d = array.shape(i);
    if (d <= 0 || d > (1 << 20)) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".shape[", i, "]: ", d, " outside 1..1048576"));
    }
    n *= d;
    if (n > (int64_t{1} << 26)) return absl::InvalidArgumentError(field + ".shape: too many values");
  }
  if (array.values_size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".values: ", array.values_size(), " values, shape needs ", n));
  }
  for (int i = 0; i < array.values_size(); ++i) {
    if (!std::isfinite(array.values(i))) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".values[", i, "]: not finite"));
    }
  }
  return absl::OkStatus();
}

namespace {

absl::Status CheckBounds(const WorldModel& model, const float* raw, int64_t rows, const std::string& field) {
  const io::VectorInputConfig& a = model.config().action;
  for (int64_t r = 0; r < rows; ++r) {
    for (int j = 0; j < a.dim; ++j) {
      const float v = raw[r * a.dim + j];
      // A small tolerance admits values that round-tripped through text.
      const float tol = 1e-5f * (a.high[j] - a.low[j]);
      if (v < a.low[j] - tol || v > a.high[j] + tol) {
        return absl::InvalidArgumentError(absl::StrCat(field, ": action ", r, " dim ", j, " = ", v,
                                                       " outside [", a.low[j], ", ", a.high[j], "]"));
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<float>> DecodeActions(const WorldModel& model, const v1::FloatArray& actions,
                                                 int64_t expected_rows, const std::string& field) {
  const int A = model.config().action.dim;
  if (expected_rows == 0 && actions.shape_size() == 0 && actions.values_size() == 0)
    return std::vector<float>{};
  if (absl::Status st = CheckFloatArray(actions, 2, field); !st.ok()) return st;
  if (actions.shape(1) != A) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".shape[1]: ", actions.shape(1), ", the model's action_dim is ", A));
  }
  if (expected_rows >= 0 && actions.shape(0) != expected_rows) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".shape[0]: ", actions.shape(0), " actions, expected ", expected_rows));
  }
  if (absl::Status st = CheckBounds(model, actions.values().data(), actions.shape(0), field); !st.ok())
    return st;
  std::vector<float> out(actions.values_size());
  NormalizeVectors(model.config().action, actions.values().data(), actions.values_size(), out.data());
  return out;
}

absl::StatusOr<std::vector<float>> DecodeCandidates(const WorldModel& model, const v1::FloatArray& candidates,
                                                    const DecodeLimits& limits, int* K, int* H) {
  const std::string field = "candidates";
  if (absl::Status st = CheckFloatArray(candidates, 3, field); !st.ok()) return st;
  const int fs = model.config().frameskip, A = model.config().action.dim;
  if (candidates.shape(0) > limits.max_candidates) {
    return absl::InvalidArgumentError(absl::StrCat("candidates.shape[0]: ", candidates.shape(0),
                                                   " candidates exceeds the limit of ",
                                                   limits.max_candidates));
  }
  if (candidates.shape(1) % fs != 0 || candidates.shape(1) / fs > kMaxHorizon) {
    return absl::InvalidArgumentError(absl::StrCat("candidates.shape[1]: ", candidates.shape(1),
                                                   " actions per chunk must be a multiple of frameskip ", fs,
                                                   " and at most ", kMaxHorizon * fs));
  }
  if (candidates.shape(2) != A) {
    return absl::InvalidArgumentError(
        absl::StrCat("candidates.shape[2]: ", candidates.shape(2), ", the model's action_dim is ", A));
  }
  *K = static_cast<int>(candidates.shape(0));
  *H = static_cast<int>(candidates.shape(1) / fs);
  const int64_t rows = candidates.shape(0) * candidates.shape(1);
  if (absl::Status st = CheckBounds(model, candidates.values().data(), rows, field); !st.ok()) return st;
  // (K, H*fs, A) raw is already laid out as (K, H, fs*A) once normalized: actions are contiguous in time.
  std::vector<float> out(candidates.values_size());
  NormalizeVectors(model.config().action, candidates.values().data(), candidates.values_size(), out.data());
  return out;
}

absl::StatusOr<DecodedSettings> DecodeSettings(const v1::PlanningSettings& s) {
  DecodedSettings d;
  if (s.has_drop_ratio() && s.has_latency_budget_ms()) {
    return absl::InvalidArgumentError("settings: set drop_ratio or latency_budget_ms, not both");
  }
  if (s.has_drop_ratio()) {
    if (!(s.drop_ratio() >= 0.0f && s.drop_ratio() < 1.0f)) {
      return absl::InvalidArgumentError(
          absl::StrCat("settings.drop_ratio: ", s.drop_ratio(), " outside [0, 1)"));
    }
    d.has_drop_ratio = true;
    d.drop_ratio = s.drop_ratio();
  }
  if (s.has_latency_budget_ms()) {
    if (!(s.latency_budget_ms() > 0 && s.latency_budget_ms() <= 3.6e6)) {
      return absl::InvalidArgumentError(
          absl::StrCat("settings.latency_budget_ms: ", s.latency_budget_ms(), " outside (0, 3600000]"));
    }
    d.has_budget = true;
    d.latency_budget_ms = s.latency_budget_ms();
  }
  if (!s.selector().empty()) {
    auto kind = ParseSelectorKind(s.selector());
    if (!kind.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("settings.selector: unknown ", ErrorValue(s.selector()),
                                                     " (expected full, random, fixed, lhs or attention)"));
    }
    d.selector = *kind;
  }
  d.seed = s.seed();
  const v1::CemSettings& c = s.cem();
  const CemOptions defaults;  // unset (zero) fields take the core's defaults
  d.cem.horizon = c.horizon() == 0 ? defaults.horizon : c.horizon();
  d.cem.samples = c.samples() == 0 ? defaults.samples : c.samples();
  d.cem.topk = c.topk() == 0 ? std::min(defaults.topk, d.cem.samples) : c.topk();
  d.cem.iterations = c.iterations() == 0 ? defaults.iterations : c.iterations();
  d.cem.init_sigma = c.init_sigma() == 0 ? defaults.init_sigma : c.init_sigma();
  d.cem.seed = s.seed();
  if (absl::Status st = ValidateCemOptions(d.cem); !st.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("settings.", st.message()));
  }
  d.warm_start = c.warm_start();
  d.execute_steps = c.execute_steps();
  if (d.execute_steps < 0 || d.execute_steps > d.cem.horizon) {
    return absl::InvalidArgumentError(
        absl::StrCat("settings.cem.execute_steps: ", d.execute_steps, " outside 0..", d.cem.horizon));
  }
  if (s.has_alpha()) {
    if (!(s.alpha() >= 0.0f && s.alpha() <= 1e6f)) {
      return absl::InvalidArgumentError(absl::StrCat("settings.alpha: ", s.alpha(), " outside [0, 1e6]"));
    }
    d.alpha = s.alpha();
  }
  return d;
}

}  // namespace sparseplan::server
