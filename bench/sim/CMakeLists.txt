# bench/sim: physics and rendering throughput per env (results in docs/sim/BENCHMARKS-sim.md).
add_executable(sim_bench sim_bench.cc)
target_link_libraries(sim_bench PRIVATE sparseplan_sim benchmark::benchmark)
