# core/: the engine. No networking, no gRPC/OpenCV/MuJoCo/libtorch headers.

add_library(sparseplan_io
  io/safetensors.cc
  io/safetensors_writer.cc
  io/safetensors_format.cc
  io/float16.cc
  io/model_config.cc
  io/model_bundle.cc
  io/model_presets.cc
)
target_include_directories(sparseplan_io PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_io PUBLIC absl::status absl::statusor absl::strings nlohmann_json::nlohmann_json)

add_library(sparseplan_ops
  ops/compute_pool.cc
  ops/linear.cc
  ops/norm.cc
  ops/attention.cc
  ops/interpolate.cc
  ops/rng.cc
)
target_include_directories(sparseplan_ops PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_ops PUBLIC Eigen3::Eigen Threads::Threads absl::synchronization)

add_library(sparseplan_model
  model/preprocess.cc
  model/vit_encoder.cc
  model/predictor.cc
  model/embedders.cc
  model/world_model.cc
  model/rollout.cc
  model/frame_cost.cc
)
target_include_directories(sparseplan_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_model PUBLIC sparseplan_io sparseplan_ops)

add_library(sparseplan_imagine
  imagine/token_subset.cc
  imagine/selectors.cc
)
target_include_directories(sparseplan_imagine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_imagine PUBLIC sparseplan_ops absl::status absl::statusor)

add_library(sparseplan_plan
  plan/ranking.cc
  plan/cem.cc
  plan/mpc_search.cc
  plan/mpc.cc
)
target_include_directories(sparseplan_plan PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_plan PUBLIC sparseplan_model sparseplan_imagine)

# Everything a consumer of the engine needs.
add_library(sparseplan_core INTERFACE)
target_link_libraries(sparseplan_core INTERFACE sparseplan_io sparseplan_ops sparseplan_model sparseplan_imagine sparseplan_plan)

# CEM samples are replayed bit for bit by the PyTorch reference: keep mean + sigma * z unfused.
set_source_files_properties(plan/cem.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
