# bench/: Google Benchmark programs.
if(SPARSEPLAN_BUILD_SIM)
  add_subdirectory(sim)
endif()
