# server/: the planning server. Depends on core/ and proto/, never the reverse.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(OpenSSL REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
# Debian's cpp-httplib is a compiled library: its pkg-config defines (CPPHTTPLIB_OPENSSL_SUPPORT, ...)
# must reach every file that includes httplib.h, so the target is linked PUBLIC.
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# The transport-neutral server: request handlers, engine, sessions, metrics, the layer both transports
# share (admission, call records, model descriptions) and the HTTP listeners with the JSON gateway. None
# of it includes grpc++ headers (sparseplan_proto still links grpc++, for its generated gRPC stubs).
add_library(sparseplan_server_core
  status_mapping.cc
  error_text.cc
  cost_model.cc
  model_repository.cc
  batcher.cc
  request_decoder.cc
  session.cc
  session_store.cc
  web_view_state.cc
  goal_cache.cc
  call_context.cc
  frame_encoding.cc
  imagination.cc
  planner_core.cc
  planner_one_shot.cc
  planner_stream.cc
)
target_include_directories(sparseplan_server_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_server_core PUBLIC sparseplan_core sparseplan_proto absl::synchronization absl::time
  opencv_core opencv_imgproc opencv_imgcodecs)
# What gRPC and the JSON gateway share: admission, the call record, Rank/Plan calls, model descriptions.
target_sources(sparseplan_server_core PRIVATE auth.cc admission.cc call_record.cc planning_call.cc
  model_description.cc)
target_link_libraries(sparseplan_server_core PUBLIC OpenSSL::SSL OpenSSL::Crypto nlohmann_json::nlohmann_json)
# Metrics and the HTTP listeners (JSON gateway, /metrics and probes).
target_sources(sparseplan_server_core PRIVATE metrics.cc metrics_endpoint.cc http_head.cc http_connection.cc openssl_context.cc http_listener.cc json_mapping.cc
  json_gateway.cc)
target_link_libraries(sparseplan_server_core PUBLIC prometheus-cpp::core PkgConfig::CPP_HTTPLIB)
# The live web view on the gateway port: its JSON (web_view.cc) and its page (web_view_page.cc).
target_sources(sparseplan_server_core PRIVATE web_view.cc web_view_page.cc)
# The log (server/log.h): spdlog, with levels and a JSON or text format.
find_package(spdlog CONFIG REQUIRED)
target_sources(sparseplan_server_core PRIVATE log.cc)
target_link_libraries(sparseplan_server_core PUBLIC spdlog::spdlog)

# The gRPC services and PlanningServer (which assembles both transports), on top of the core.
add_library(sparseplan_server_lib grpc_status.cc services.cc parse_error_interceptor.cc planning_server.cc)
target_link_libraries(sparseplan_server_lib PUBLIC sparseplan_server_core gRPC::grpc++_reflection)

find_package(CLI11 CONFIG REQUIRED)
# The binary's command line and --config file (server/server_flags.h): a library, so its test calls it.
add_library(sparseplan_server_flags server_flags.cc)
target_link_libraries(sparseplan_server_flags PUBLIC sparseplan_server_lib PRIVATE CLI11::CLI11
  nlohmann_json::nlohmann_json)
add_executable(sparseplan-server server_main.cc)
target_link_libraries(sparseplan-server PRIVATE sparseplan_server_flags)
target_compile_definitions(sparseplan-server PRIVATE SPARSEPLAN_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
target_link_libraries(sparseplan_server_flags PUBLIC sparseplan_cli_support)  # cli/: --version, share/ lookup
