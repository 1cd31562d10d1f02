# tests/ops: the engine's kernels (thread pool, GEMM, LayerNorm, attention, resampling, RNG) against naive
# double-precision references and their documented properties.
sparseplan_test(ops_compute_pool_test SOURCES compute_pool_test.cc LIBS sparseplan_core)
sparseplan_test(ops_linear_test SOURCES linear_test.cc LIBS sparseplan_core)
sparseplan_test(ops_norm_test SOURCES norm_test.cc LIBS sparseplan_core)
sparseplan_test(ops_attention_test SOURCES attention_test.cc LIBS sparseplan_core)
sparseplan_test(ops_interpolate_test SOURCES interpolate_test.cc LIBS sparseplan_core)
sparseplan_test(ops_rng_test SOURCES rng_test.cc LIBS sparseplan_core)
