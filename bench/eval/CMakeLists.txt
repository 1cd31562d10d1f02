# bench/eval/: sparseplan-eval, the closed-loop evaluator (in process on the engine), and its diagnostic
# planners that imagine in copies of the simulator. Evaluation only: nothing here links into server/.
find_package(CLI11 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_library(sparseplan_eval
  wilson.cc stopping_rule.cc model_planner.cc sim_planner.cc episode.cc report.cc calibration.cc objective.cc
  goal_source.cc eval_run.cc)
target_include_directories(sparseplan_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_eval PUBLIC sparseplan_core sparseplan_sim sparseplan_sim_data sparseplan_action_queue absl::status absl::statusor
  absl::strings absl::str_format nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs)

# The binary: its flags, then RunEvaluation (eval_run.h) or the calibration.
add_executable(sparseplan-eval eval_main.cc)
target_link_libraries(sparseplan-eval PRIVATE sparseplan_eval sparseplan_cli_support)
