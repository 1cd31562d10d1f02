# loadtest/: load generator for the planning server (closed-loop robots or open-loop Poisson arrivals).
find_package(CLI11 CONFIG REQUIRED)
add_executable(sparseplan-loadgen loadgen_main.cc)
target_link_libraries(sparseplan-loadgen PRIVATE sparseplan_proto gRPC::grpc++ CLI11::CLI11 nlohmann_json::nlohmann_json
  absl::synchronization absl::time)
target_include_directories(sparseplan-loadgen PRIVATE ${PROJECT_SOURCE_DIR})
