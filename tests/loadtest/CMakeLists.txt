# loadtest/: the load generator (every mode) against the real server, and the benchmark's summary script.
add_test(NAME loadtest_loadgen_test
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/loadgen_test.py
          --server $<TARGET_FILE:sparseplan-server> --loadgen $<TARGET_FILE:sparseplan-loadgen>
          --summarize ${PROJECT_SOURCE_DIR}/loadtest/summarize_batching.py)
set_tests_properties(loadtest_loadgen_test PROPERTIES TIMEOUT 300 LABELS loadtest
                     ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
