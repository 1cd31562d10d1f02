# loadtest/: the load generator (every mode) against the real server, and the benchmark's summary script.
sparseplan_test(loadtest_latency_histogram_test SOURCES latency_histogram_test.cc LABELS loadtest)
sparseplan_test(loadtest_loadgen_options_test SOURCES loadgen_options_test.cc LIBS sparseplan_loadgen LABELS loadtest)
add_test(NAME loadtest_loadgen_test
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/loadgen_test.py
          --server $<TARGET_FILE:sparseplan-server> --loadgen $<TARGET_FILE:sparseplan-loadgen>
          --summarize ${PROJECT_SOURCE_DIR}/loadtest/summarize_batching.py)
set_tests_properties(loadtest_loadgen_test PROPERTIES TIMEOUT 300 LABELS loadtest
                     ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)

# The soak, shortened for CI (the 30-minute run is a documented command, docs/BENCHMARKS.md): 2 minutes of
# stream churn, stream bursts, unary load and bad input; fails when the median steady RSS of the last
# third after the 30 s warm-up is over 10% above that of the first third, or when a well-formed call
# fails or a bad one is not refused.
find_program(GRPC_PYTHON_PLUGIN grpc_python_plugin)
if(GRPC_PYTHON_PLUGIN AND EXISTS /usr/bin/python3)
  add_test(NAME loadtest_soak_test
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/loadtest/soak.py
            --server $<TARGET_FILE:sparseplan-server> --protoc $<TARGET_FILE:protobuf::protoc>
            --grpc-python-plugin ${GRPC_PYTHON_PLUGIN} --proto-dir ${PROJECT_SOURCE_DIR}/proto
            --duration 120 --burst-every 20)
  # RUN_SERIAL: two minutes of load on both cores would skew the timing of tests beside it.
  set_tests_properties(loadtest_soak_test PROPERTIES TIMEOUT 300 LABELS loadtest RUN_SERIAL TRUE
                       ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
endif()

# Fault drills (loadtest/drills.py): the server killed mid-episode under 4 streaming robots, restarted, or
# with a second server the robots fail over to (each finishes, its action log has every timestep exactly
# once), and SIGTERM under Rank load (every call OK or UNAVAILABLE, exit 0).
add_test(NAME loadtest_drill_kill
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/loadtest/drills.py kill --server $<TARGET_FILE:sparseplan-server>
          --robot $<TARGET_FILE:sparseplan-robot> --robots 4 --steps 200)
add_test(NAME loadtest_drill_failover
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/loadtest/drills.py kill --failover
          --server $<TARGET_FILE:sparseplan-server> --robot $<TARGET_FILE:sparseplan-robot> --robots 4 --steps 200)
add_test(NAME loadtest_drill_drain
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/loadtest/drills.py drain --server $<TARGET_FILE:sparseplan-server>
          --loadgen $<TARGET_FILE:sparseplan-loadgen>)
# Eight robots (default flags) start at once: no robot gives up on a reply while their first plans share
# the engine (each budgeted CEM search ends when another iteration would end past its budget).
add_test(NAME loadtest_drill_crowd
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/loadtest/drills.py crowd --server $<TARGET_FILE:sparseplan-server>
          --robot $<TARGET_FILE:sparseplan-robot> --robots 8 --steps 100)
# The neighbours drill's pipeline: 8 Stream robots beside a slow consumer and sparseplan-misbehave; every
# robot call OK and every malformed call INVALID_ARGUMENT. Its latency ratio is a benchmark
# (docs/BENCHMARKS.md), not checked on a CI machine shared with other tests (--max-ratio 0).
add_test(NAME loadtest_drill_neighbours
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/loadtest/drills.py neighbours --server $<TARGET_FILE:sparseplan-server>
          --loadgen $<TARGET_FILE:sparseplan-loadgen> --misbehave $<TARGET_FILE:sparseplan-misbehave> --seconds 3
          --max-ratio 0)
set_tests_properties(loadtest_drill_kill loadtest_drill_failover loadtest_drill_crowd loadtest_drill_drain
                     loadtest_drill_neighbours PROPERTIES TIMEOUT 240 LABELS loadtest
                     ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
# RUN_SERIAL for the kill drills: 4 robots plan in real time against 10 s reply timeouts; on a slow 2-core
# machine a CPU-heavy test beside them (seen: train_training_test) delayed the first chunks past 10 s.
set_tests_properties(loadtest_drill_kill loadtest_drill_failover loadtest_drill_crowd PROPERTIES RUN_SERIAL TRUE)
