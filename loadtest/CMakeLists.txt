# loadtest/: load generator for the planning server (closed-loop robots or open-loop Poisson arrivals).
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_executable(sparseplan-loadgen loadgen_main.cc)
target_link_libraries(sparseplan-loadgen PRIVATE sparseplan_proto gRPC::grpc++ CLI11::CLI11 nlohmann_json::nlohmann_json
  absl::synchronization absl::time absl::str_format opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(sparseplan-loadgen PRIVATE ${PROJECT_SOURCE_DIR})

# In-process: engine time per job vs jobs per RunRollouts call (the ceiling of batching's gain).
add_executable(sparseplan-batch-scaling batch_scaling_main.cc)
target_link_libraries(sparseplan-batch-scaling PRIVATE sparseplan_core CLI11::CLI11)
target_include_directories(sparseplan-batch-scaling PRIVATE ${PROJECT_SOURCE_DIR})

# The neighbours drill's misbehaving client: malformed Rank and Stream calls at a steady rate.
add_executable(sparseplan-misbehave misbehave_main.cc)
target_link_libraries(sparseplan-misbehave PRIVATE sparseplan_proto gRPC::grpc++ CLI11::CLI11 nlohmann_json::nlohmann_json
  absl::synchronization)
target_include_directories(sparseplan-misbehave PRIVATE ${PROJECT_SOURCE_DIR})
