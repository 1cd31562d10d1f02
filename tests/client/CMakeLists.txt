# tests/client: the client library and the robot programs. Unit tests run the async loop on a fake
# clock and transport; the end-to-end tests drive the real sparseplan-server and sparseplan-robot /
# sparseplan binaries on loopback (each starts its own server on 127.0.0.1:0, so they run in parallel).
sparseplan_test(client_action_queue_test SOURCES action_queue_test.cc LIBS sparseplan_client LABELS client)
# The async robot loop (AsyncRobotTest, async_robot_fixture.h), one file per concept.
sparseplan_test(client_async_robot_observations_test SOURCES async_robot_observations_test.cc LIBS sparseplan_client LABELS client)
sparseplan_test(client_async_robot_chunks_test SOURCES async_robot_chunks_test.cc LIBS sparseplan_client LABELS client)
sparseplan_test(client_async_robot_resilience_test SOURCES async_robot_resilience_test.cc LIBS sparseplan_client LABELS client)
sparseplan_test(client_async_robot_proposals_test SOURCES async_robot_proposals_test.cc LIBS sparseplan_client LABELS client)
sparseplan_test(client_async_robot_options_test SOURCES async_robot_options_test.cc LIBS sparseplan_client LABELS client)
sparseplan_test(client_planner_client_test SOURCES planner_client_test.cc LIBS sparseplan_client LABELS client)
sparseplan_test(client_proposal_source_test SOURCES proposal_source_test.cc LIBS sparseplan_client_sim LABELS client)
sparseplan_test(client_float_array_json_test SOURCES float_array_json_test.cc LIBS sparseplan_client LABELS client)

# End-to-end, through the process harness (tests/support; it builds the server, these the other binaries).
sparseplan_test(client_robot_e2e_test SOURCES robot_e2e_test.cc
  LIBS sparseplan_test_support nlohmann_json::nlohmann_json LABELS client e2e)
sparseplan_test(client_cli_e2e_test SOURCES cli_e2e_test.cc
  LIBS sparseplan_test_support sparseplan_client nlohmann_json::nlohmann_json LABELS client e2e)
add_dependencies(client_robot_e2e_test sparseplan-robot)
add_dependencies(client_cli_e2e_test sparseplan-robot sparseplan)
set_tests_properties(client_robot_e2e_test client_cli_e2e_test PROPERTIES TIMEOUT 180)

# Client-side load balancing over two real server replicas (round_robin, pick_first, failover of a robot).
sparseplan_test(client_load_balancing_test SOURCES load_balancing_test.cc
  LIBS sparseplan_test_support sparseplan_client gateway_test_support sparseplan_request_testing
    nlohmann_json::nlohmann_json LABELS client e2e)
add_dependencies(client_load_balancing_test sparseplan-robot)
set_tests_properties(client_load_balancing_test PROPERTIES TIMEOUT 180)
