# tests/gateway: the JSON gateway and the metrics/probe endpoint, driven through the real
# sparseplan-server binary on loopback with libcurl (and a gRPC client for transport parity).
find_package(CURL REQUIRED)

# The HTTP client and request bodies; the tests that start the server add its harness (tests/support).
add_library(gateway_test_support STATIC http_client.cc api_requests.cc)
target_include_directories(gateway_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gateway_test_support PUBLIC CURL::libcurl nlohmann_json::nlohmann_json absl::statusor
  absl::strings GTest::gtest)

foreach(name gateway_api_test gateway_ops_test)
  sparseplan_test(${name} SOURCES ${name}.cc LIBS gateway_test_support sparseplan_test_support sparseplan_proto
    sparseplan_request_testing LABELS "server;gateway")
  set_tests_properties(${name} PROPERTIES TIMEOUT 300)
endforeach()

# The bad-input table over HTTP (the table: tests/server/bad_input_table.h).
sparseplan_test(gateway_bad_input_test SOURCES gateway_bad_input_test.cc
  LIBS sparseplan_server_lib gateway_test_support sparseplan_test_support sparseplan_request_testing
  LABELS "server;gateway")
set_tests_properties(gateway_bad_input_test PROPERTIES TIMEOUT 300)

# In process: the metrics registry, the JSON forms, the HTTP listener and the web view's JSON.
sparseplan_test(gateway_unit_test SOURCES metrics_test.cc json_mapping_test.cc http_listener_test.cc
  hostile_clients_test.cc web_view_json_test.cc
  LIBS sparseplan_server_lib gateway_test_support LABELS "server;gateway")

# The live web view with the real server and the real robot, and in headless Chromium (its checks skip
# without a chromium binary); the screenshot goes to artifacts/web_view.png in this build folder.
if(TARGET sparseplan-robot)
  sparseplan_test(web_view_test SOURCES web_view_test.cc
    LIBS gateway_test_support sparseplan_test_support absl::strings LABELS "server;gateway;e2e")
  add_dependencies(web_view_test sparseplan-robot)
  target_compile_definitions(web_view_test PRIVATE
    SPARSEPLAN_WEB_VIEW_ARTIFACTS="${CMAKE_CURRENT_BINARY_DIR}/artifacts")
  set_tests_properties(web_view_test PROPERTIES TIMEOUT 300)
endif()
