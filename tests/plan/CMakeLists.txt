# tests/plan: candidate ranking, the CEM state machine (on analytic costs and on a small random model),
# the MPC step (MpcSearch) and the MPC planner.
sparseplan_test(plan_ranking_test SOURCES ranking_test.cc LIBS sparseplan_core)
sparseplan_test(plan_cem_test SOURCES cem_test.cc LIBS sparseplan_core)
sparseplan_test(plan_mpc_search_test SOURCES mpc_search_test.cc LIBS sparseplan_core)
sparseplan_test(plan_mpc_test SOURCES mpc_test.cc LIBS sparseplan_core)
