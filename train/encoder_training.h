// TrainEncoder: masked-autoencoder pre-training of the ViT encoder on a dataset's frames, no labels.
//
// Writes into out_dir: encoder.json (a model.json whose encoder part is the trained encoder and whose
// action/proprio parts carry the dataset's statistics), encoder.safetensors ("encoder.*" tensors only),
// checkpoint.safetensors (encoder + decoder + optimizer state, every checkpoint_every steps; a rerun with
// the same out_dir resumes from it) and train.log. Deterministic for a seed: batch and mask draws at step
// s depend only on (seed, s), so a resumed run gives the same weights as an uninterrupted one.
#ifndef SPARSEPLAN_TRAIN_ENCODER_TRAINING_H_
#define SPARSEPLAN_TRAIN_ENCODER_TRAINING_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/io/model_config.h"
#include "train/mae.h"
#include "train/training_common.h"

namespace sparseplan::train {

struct EncoderTrainOptions {
  std::string data_dir;       // a sparseplan-datagen dataset; REQUIRED
  std::string out_dir;        // REQUIRED
  io::EncoderConfig encoder;  // image_size must equal the dataset's frame size or frames are resized
  MaeOptions mae;
  int64_t steps = 2000;
  int batch = 64;
  double lr = 1e-3;
  int64_t warmup = 100;
  double weight_decay = 0.05;
  uint64_t seed = 0;
  int64_t checkpoint_every = 500;
  bool bf16 = true;  // CPU autocast to bfloat16 for the matrix products
  int64_t stop_after =
      0;  // > 0: stop (checkpointed) after this many steps of this invocation; rerun to go on
};

absl::StatusOr<TrainSummary> TrainEncoder(const EncoderTrainOptions& options);

}  // namespace sparseplan::train

#endif  // SPARSEPLAN_TRAIN_ENCODER_TRAINING_H_
