// Frame encoding: a request's images and proprio -> encoded frames (decoding, validation, one encoder
// call on the request's own thread).
#ifndef SPARSEPLAN_SERVER_FRAME_ENCODING_H_
#define SPARSEPLAN_SERVER_FRAME_ENCODING_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/model/world_model.h"
#include "server/call_context.h"
#include "server/encoded_frames.h"
#include "server/request_decoder.h"
#include "sparseplan/v1/types.pb.h"

namespace sparseplan::server {

// One observation or goal of a request; `field` names it in errors ("history.observations[1]").
struct FrameInput {
  const v1::Image* image = nullptr;
  const google::protobuf::RepeatedField<float>* proprio = nullptr;
  std::string field;
};

// Decodes and validates every input (InvalidArgument naming "<field>.image" or "<field>.proprio"), then
// encodes them in one encoder call, unless the caller is gone by then (CheckCallLive: the encoder is
// not run). Adds the decode and encode time to *timings. Frames come back in input order, their
// timesteps unset. An image's tokens may differ in the last bits with the other images of its call.
// `images`, when given, receives the decoded images too (input order; the web view shows them).
absl::StatusOr<std::vector<EncodedFrame>> EncodeFrames(const WorldModel& model, const DecodeLimits& limits,
                                                       const std::vector<FrameInput>& inputs,
                                                       const CallContext& call, TimingsAcc* timings,
                                                       std::vector<DecodedImage>* images = nullptr);

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_FRAME_ENCODING_H_
