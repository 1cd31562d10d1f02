# bench/: Google Benchmark programs (not run by ctest; results go to docs/BENCHMARKS.md).
add_executable(engine_bench engine_bench.cc)
target_link_libraries(engine_bench PRIVATE sparseplan_core benchmark::benchmark)
target_include_directories(engine_bench PRIVATE ${PROJECT_SOURCE_DIR})

if(SPARSEPLAN_BUILD_SIM)
  add_subdirectory(sim)
  if(SPARSEPLAN_BUILD_SERVER)  # the evaluator's realtime clock uses client/'s action queue
    add_subdirectory(eval)
  endif()
endif()
