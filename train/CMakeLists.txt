# train/: the libtorch trainer (sparseplan-train). Optional: only this folder and tests/train need libtorch.
# Encoder pre-training (MAE), the feature cache, predictor training with randomized grouped attention,
# export to engine bundles and the validation report.
find_package(CLI11 CONFIG REQUIRED)

add_library(sparseplan_train
  progress.cc
  dataset_frames.cc
  param_store.cc
  adamw.cc
  training_common.cc
  grouped_mask.cc
  vit_model.cc
  mae.cc
  predictor_model.cc
  bundle_export.cc
  feature_cache.cc
  encoder_training.cc
  predictor_training.cc
  validation.cc
)
target_include_directories(sparseplan_train PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_train
  PUBLIC sparseplan_core sparseplan_sim_data sparseplan_sim torch absl::status absl::statusor absl::strings
         nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
# One precompiled torch header: each libtorch translation unit otherwise spends most of its time in it.
target_precompile_headers(sparseplan_train PRIVATE <torch/torch.h>)

add_executable(sparseplan-train train_main.cc)
target_link_libraries(sparseplan-train PRIVATE sparseplan_train sparseplan_cli_support)
