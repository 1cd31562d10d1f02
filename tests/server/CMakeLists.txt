# tests/server: integration tests that drive the real sparseplan-server binary on loopback (STYLE.md 11).
# Each test starts its own server process on 127.0.0.1:0, so ctest may run them in parallel.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)

# Request builders and the bad-input table (also used by the gateway's tests).
add_library(sparseplan_request_testing STATIC request_builders.cc bad_input_table.cc)
target_include_directories(sparseplan_request_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_request_testing PUBLIC sparseplan_proto gRPC::grpc++ opencv_core opencv_imgproc
  opencv_imgcodecs)

# Client stubs of grpc.reflection.v1alpha (what gRPC 1.51 serves). Only test binaries that do not link
# grpc++_reflection may hold them: a second registration of reflection.proto aborts at start.
set(REFLECTION_PROTO /usr/share/grpc-proto/grpc/reflection/v1alpha/reflection.proto)
set(REFLECTION_GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${REFLECTION_GEN})
set(REFLECTION_SRCS ${REFLECTION_GEN}/grpc/reflection/v1alpha/reflection.pb.cc
  ${REFLECTION_GEN}/grpc/reflection/v1alpha/reflection.grpc.pb.cc)
add_custom_command(
  OUTPUT ${REFLECTION_SRCS}
    ${REFLECTION_GEN}/grpc/reflection/v1alpha/reflection.pb.h
    ${REFLECTION_GEN}/grpc/reflection/v1alpha/reflection.grpc.pb.h
  COMMAND protobuf::protoc --proto_path=/usr/share/grpc-proto --cpp_out=${REFLECTION_GEN} --grpc_out=${REFLECTION_GEN}
    --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin> ${REFLECTION_PROTO}
  DEPENDS ${REFLECTION_PROTO}
  COMMENT "protoc grpc/reflection/v1alpha/reflection.proto (test client)")
add_library(sparseplan_reflection_client STATIC ${REFLECTION_SRCS})
target_include_directories(sparseplan_reflection_client PUBLIC ${REFLECTION_GEN})
target_link_libraries(sparseplan_reflection_client PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(sparseplan_reflection_client PRIVATE -w)

# sparseplan_server_test(NAME SOURCE [LIBS...]): a GoogleTest binary with a time bound and the label, with
# the server process harness (tests/support) and the request builders.
function(sparseplan_server_test name source)
  sparseplan_test(${name} SOURCES ${source} LIBS sparseplan_test_support sparseplan_request_testing ${ARGN}
    LABELS server)
  set_tests_properties(${name} PROPERTIES TIMEOUT 120)
endfunction()

# In process: the batcher's admission and expiry rules on a tiny model.
sparseplan_test(server_batcher_test SOURCES batcher_test.cc LIBS sparseplan_server_lib LABELS server)
sparseplan_test(server_cost_model_test SOURCES cost_model_test.cc LIBS sparseplan_server_core LABELS server)
sparseplan_test(server_reply_gate_test SOURCES reply_gate_test.cc LIBS sparseplan_server_lib LABELS server)
# In process: the binary's flags and --config file; and the binary's exit status for usage errors.
sparseplan_test(server_flags_test SOURCES server_flags_test.cc LIBS sparseplan_server_flags sparseplan_test_support
  LABELS server)

# Every RPC once (RpcTest, rpc_fixture.h), one file per concept.
sparseplan_server_test(server_rpc_planning_test rpc_planning_test.cc sparseplan_core)
sparseplan_server_test(server_rpc_stream_test rpc_stream_test.cc sparseplan_core)
sparseplan_server_test(server_rpc_models_test rpc_models_test.cc sparseplan_reflection_client sparseplan_core)
sparseplan_server_test(server_rpc_cls_model_test rpc_cls_model_test.cc sparseplan_core)
sparseplan_server_test(server_stream_resume_test stream_resume_test.cc)
sparseplan_server_test(server_queued_actions_test queued_actions_test.cc)
sparseplan_server_test(server_overload_test overload_test.cc)
sparseplan_server_test(server_security_test security_test.cc sparseplan_core)
sparseplan_server_test(server_tls_rotation_test tls_rotation_test.cc)
sparseplan_server_test(server_model_reload_test model_reload_test.cc sparseplan_core)
sparseplan_server_test(server_drain_test drain_test.cc)
sparseplan_server_test(server_bad_input_test bad_input_test.cc)
sparseplan_server_test(server_bounded_work_test bounded_work_test.cc)
# The served Stream step against core's MpcPlanner on the same bundle: bitwise equal.
sparseplan_server_test(server_served_equals_in_process_test served_equals_in_process_test.cc sparseplan_core)
target_compile_definitions(server_served_equals_in_process_test PRIVATE SPARSEPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Its overload case compares the server's predictions (calibrated at start) with a time measured later:
# both must see the same machine, so nothing runs beside it (a load generator beside it once failed CI).
set_tests_properties(server_bounded_work_test PROPERTIES RUN_SERIAL TRUE)
# Rank/Plan session_id goal cache: the real server, plus the GoalCache rules in process.
sparseplan_server_test(server_goal_cache_test goal_cache_test.cc sparseplan_server_lib sparseplan_core)

# Interoperability: Debian's python3-grpcio against the C++ server, with stubs generated at test time by
# the system protoc and grpc_python_plugin (python3-grpc-tools bundles a protoc too old for proto3 optional).
find_program(GRPC_PYTHON_PLUGIN grpc_python_plugin)
if(GRPC_PYTHON_PLUGIN AND EXISTS /usr/bin/python3)
  add_test(NAME server_python_interop_test
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python_interop_test.py
      --server $<TARGET_FILE:sparseplan-server>
      --protoc $<TARGET_FILE:protobuf::protoc>
      --grpc-python-plugin ${GRPC_PYTHON_PLUGIN}
      --proto-dir ${PROJECT_SOURCE_DIR}/proto
      --grpc-proto-dir /usr/share/grpc-proto)
  set_tests_properties(server_python_interop_test PROPERTIES TIMEOUT 120 LABELS server)
else()
  message(STATUS "tests/server: grpc_python_plugin or /usr/bin/python3 missing; skipping server_python_interop_test")
endif()
