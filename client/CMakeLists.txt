# client/: the client library (channel, retries, async robot loop), the simulated robot and the
# command-line tool. Shares only proto/ with the server, never its code. The library, its headers and the
# generated protos are installed (cmake/SparseplanInstall.cmake): outside projects include them as
# "client/planner_client.h" and "sparseplan/v1/planner.pb.h", as here.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(CLI11 CONFIG REQUIRED)

# The Proposer contract (remote proposal policies), generated like proto/ and importing its types.
set(PROPOSER_PROTO ${CMAKE_CURRENT_SOURCE_DIR}/proto/sparseplan/proposer/v1/proposer.proto)
set(PROPOSER_GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${PROPOSER_GEN})
set(PROPOSER_BASE ${PROPOSER_GEN}/sparseplan/proposer/v1/proposer)
add_custom_command(
  OUTPUT ${PROPOSER_BASE}.pb.cc ${PROPOSER_BASE}.pb.h ${PROPOSER_BASE}.grpc.pb.cc ${PROPOSER_BASE}.grpc.pb.h
  COMMAND protobuf::protoc
    --proto_path=${CMAKE_CURRENT_SOURCE_DIR}/proto --proto_path=${PROJECT_SOURCE_DIR}/proto
    --cpp_out=${PROPOSER_GEN} --grpc_out=${PROPOSER_GEN}
    --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
    ${PROPOSER_PROTO}
  DEPENDS ${PROPOSER_PROTO}
  COMMENT "protoc sparseplan/proposer/v1/proposer.proto")
add_library(sparseplan_proposer_proto ${PROPOSER_BASE}.pb.cc ${PROPOSER_BASE}.grpc.pb.cc)
target_sources(sparseplan_proposer_proto PUBLIC FILE_SET HEADERS BASE_DIRS ${PROPOSER_GEN}
  FILES ${PROPOSER_BASE}.pb.h ${PROPOSER_BASE}.grpc.pb.h)
target_link_libraries(sparseplan_proposer_proto PUBLIC sparseplan_proto)
target_compile_options(sparseplan_proposer_proto PRIVATE -w)

# The action queue alone (no gRPC): the closed-loop evaluator's realtime clock uses it too.
add_library(sparseplan_action_queue action_queue.cc)
target_sources(sparseplan_action_queue PUBLIC FILE_SET HEADERS BASE_DIRS ${PROJECT_SOURCE_DIR} FILES action_queue.h)
target_link_libraries(sparseplan_action_queue PUBLIC absl::status absl::statusor absl::strings)

add_library(sparseplan_client
  image_codec.cc
  planner_client.cc
  grpc_stream_transport.cc
  proposal_source.cc
  async_robot_options.cc
  robot_history.cc
  async_robot.cc
  float_array_json.cc
  report_json.cc
)
# The public headers (installed under include/sparseplan/client/); the sim robot's are not.
target_sources(sparseplan_client PUBLIC FILE_SET HEADERS BASE_DIRS ${PROJECT_SOURCE_DIR} FILES
  planner_client.h grpc_stream_transport.h chunk_transport.h clock.h robot_io.h async_robot.h
  async_robot_options.h robot_history.h proposal_source.h image_codec.h float_array_json.h
  report_json.h)
target_compile_features(sparseplan_client PUBLIC cxx_std_20)
target_link_libraries(sparseplan_client
  PUBLIC sparseplan_action_queue sparseplan_proto sparseplan_proposer_proto gRPC::grpc++ absl::status absl::statusor absl::strings
    absl::str_format absl::synchronization absl::time nlohmann_json::nlohmann_json
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)

add_executable(sparseplan cli_main.cc)
target_link_libraries(sparseplan PRIVATE sparseplan_client sparseplan_cli_support)

if(SPARSEPLAN_BUILD_SIM)
  # The simulated robot: MuJoCo envs as RobotIo, scripted experts as proposal policies, and the robot run
  # (episodes against a server and their report) that sparseplan-robot's main calls.
  add_library(sparseplan_client_sim sim_robot.cc expert_proposals.cc episode_media.cc robot_run.cc)
  target_link_libraries(sparseplan_client_sim PUBLIC sparseplan_client sparseplan_sim
    PRIVATE sparseplan_sim_viewer opencv_core opencv_imgproc)
  add_executable(sparseplan-robot robot_main.cc)
  target_link_libraries(sparseplan-robot PRIVATE sparseplan_client_sim sparseplan_cli_support)
endif()
