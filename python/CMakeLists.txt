# python/: the Python client package `sparseplan` (stdlib + python3-grpcio + python3-protobuf; numpy optional).
#
# The build tree gets an importable package, build/<preset>/python/lib/sparseplan: the sources of
# python/sparseplan plus the protobuf / gRPC modules generated from proto/ (and grpc/health/v1) by
# protoc and grpc_python_plugin, the same generation `pip install ./python` runs (python/build_stubs.py).
# Nothing generated is committed. The tests (python_client_*) drive the real sparseplan-server.
find_program(GRPC_PYTHON_PLUGIN grpc_python_plugin)
set(SPARSEPLAN_HEALTH_PROTO /usr/share/grpc-proto/grpc/health/v1/health.proto)
if(NOT GRPC_PYTHON_PLUGIN OR NOT EXISTS /usr/bin/python3 OR NOT EXISTS ${SPARSEPLAN_HEALTH_PROTO})
  message(STATUS "python/: grpc_python_plugin, /usr/bin/python3 or ${SPARSEPLAN_HEALTH_PROTO} missing; "
    "skipping the Python client")
  return()
endif()

set(SPARSEPLAN_PYTHON_LIB ${CMAKE_CURRENT_BINARY_DIR}/lib)
file(GLOB SPARSEPLAN_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sparseplan/*.py)
file(GLOB SPARSEPLAN_API_PROTOS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/proto/sparseplan/v1/*.proto)
set(SPARSEPLAN_PYTHON_STAMP ${CMAKE_CURRENT_BINARY_DIR}/sparseplan_python.stamp)
add_custom_command(
  OUTPUT ${SPARSEPLAN_PYTHON_STAMP}
  # From scratch each time, so a module removed from the sources does not linger in the build tree.
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${SPARSEPLAN_PYTHON_LIB}
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/build_stubs.py
    --out ${SPARSEPLAN_PYTHON_LIB} --sources ${CMAKE_CURRENT_SOURCE_DIR}/sparseplan
    --protoc $<TARGET_FILE:protobuf::protoc> --grpc-python-plugin ${GRPC_PYTHON_PLUGIN}
    --proto-dir ${PROJECT_SOURCE_DIR}/proto --grpc-proto-dir /usr/share/grpc-proto
    --stamp ${SPARSEPLAN_PYTHON_STAMP}
  DEPENDS ${SPARSEPLAN_PYTHON_SOURCES} ${SPARSEPLAN_API_PROTOS} ${SPARSEPLAN_HEALTH_PROTO}
    ${CMAKE_CURRENT_SOURCE_DIR}/build_stubs.py
  COMMENT "Python client: python/sparseplan + protoc stubs -> ${SPARSEPLAN_PYTHON_LIB}"
  VERBATIM)
add_custom_target(sparseplan_python ALL DEPENDS ${SPARSEPLAN_PYTHON_STAMP})

if(NOT SPARSEPLAN_BUILD_TESTS)
  return()
endif()

# sparseplan_python_test(NAME SCRIPT [ARGS...]): python/tests/SCRIPT with the build tree's package on
# PYTHONPATH and the real server; each test starts its own servers on 127.0.0.1:0 (parallel-safe).
function(sparseplan_python_test name script)
  add_test(NAME ${name}
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/${script}
      --server $<TARGET_FILE:sparseplan-server> --models ${PROJECT_SOURCE_DIR}/models ${ARGN})
  set_tests_properties(${name} PROPERTIES TIMEOUT 120 LABELS "server;python"
    ENVIRONMENT "PYTHONPATH=${SPARSEPLAN_PYTHON_LIB};PYTHONDONTWRITEBYTECODE=1")
endfunction()

# No server: errors, arrays, images, settings, the action queue and the stream loop on a scripted transport.
sparseplan_python_test(python_client_unit_test unit_test.py)
# Rank, Plan, Models and Health with numpy, list and PNG inputs.
sparseplan_python_test(python_client_planning_test planning_test.py)
# The Stream session iterator over short episodes (several chunks), and a refused open.
sparseplan_python_test(python_client_stream_test stream_test.py)
# Typed errors: INVALID_ARGUMENT naming the field, keys, NOT_FOUND, overload with a retry hint, deadlines.
sparseplan_python_test(python_client_errors_test errors_test.py)
# examples/quickstart.py end to end against a server.
sparseplan_python_test(python_client_quickstart_test quickstart_test.py)
# `pip install --no-index --no-build-isolation ./python` into a fresh venv, then one Rank.
sparseplan_python_test(python_client_pip_install_test pip_install_test.py
  --source-dir ${PROJECT_SOURCE_DIR} --protoc $<TARGET_FILE:protobuf::protoc>
  --grpc-python-plugin ${GRPC_PYTHON_PLUGIN})
