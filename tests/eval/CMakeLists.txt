# tests/eval: the closed-loop evaluator: interval and stopping-rule math, goal sources, the stop calibration, the diagnostic planners on a
# case with a known optimum, and a smoke run of sparseplan-eval (pipeline and JSON, not the numbers).
sparseplan_test(eval_wilson_test SOURCES wilson_test.cc LIBS sparseplan_eval LABELS eval)
sparseplan_test(eval_stopping_rule_test SOURCES stopping_rule_test.cc LIBS sparseplan_eval LABELS eval)
sparseplan_test(eval_sim_planner_test SOURCES sim_planner_test.cc LIBS sparseplan_eval LABELS eval)
target_compile_definitions(eval_sim_planner_test PRIVATE SPARSEPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
sparseplan_test(eval_goal_source_test SOURCES goal_source_test.cc LIBS sparseplan_eval LABELS eval)
sparseplan_test(eval_calibration_test SOURCES calibration_test.cc LIBS sparseplan_eval LABELS eval)
target_compile_definitions(eval_calibration_test PRIVATE SPARSEPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME eval_smoke_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/eval_smoke_test.py $<TARGET_FILE:sparseplan-eval>
                 ${PROJECT_SOURCE_DIR}/models/pointmaze)
set_tests_properties(eval_smoke_test PROPERTIES LABELS eval TIMEOUT 600)
