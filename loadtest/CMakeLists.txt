# loadtest/: load generator for the planning server (closed-loop robots or open-loop Poisson arrivals).
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
# The load generator as a library (synthetic robots, measured runs, rate sweeps); its main parses flags.
add_library(sparseplan_loadgen loadgen.cc loadgen_options.cc synthetic_robot.cc sweep_plot.cc)
target_include_directories(sparseplan_loadgen PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_loadgen
  PUBLIC sparseplan_proto gRPC::grpc++ nlohmann_json::nlohmann_json absl::status absl::statusor
  PRIVATE sparseplan_client absl::strings absl::str_format opencv_core opencv_imgproc opencv_imgcodecs)
add_executable(sparseplan-loadgen loadgen_main.cc)
target_link_libraries(sparseplan-loadgen PRIVATE sparseplan_loadgen sparseplan_cli_support absl::synchronization)

# In-process: engine time per job vs jobs per RunRollouts call (the ceiling of batching's gain).
add_executable(sparseplan-batch-scaling batch_scaling_main.cc)
target_link_libraries(sparseplan-batch-scaling PRIVATE sparseplan_core sparseplan_cli_support)
target_include_directories(sparseplan-batch-scaling PRIVATE ${PROJECT_SOURCE_DIR})

# The neighbours drill's misbehaving client: malformed Rank and Stream calls at a steady rate.
add_executable(sparseplan-misbehave misbehave_main.cc)
target_link_libraries(sparseplan-misbehave PRIVATE sparseplan_proto gRPC::grpc++ sparseplan_cli_support nlohmann_json::nlohmann_json
  absl::synchronization)
target_include_directories(sparseplan-misbehave PRIVATE ${PROJECT_SOURCE_DIR})
