# tests/sim: environments, rendering, datasets. Kept fast (tiny datasets, 64 px frames) and deterministic.
sparseplan_test(sim_mujoco_runtime_test SOURCES mujoco_runtime_test.cc LIBS sparseplan_sim LABELS sim)
sparseplan_test(sim_env_test SOURCES env_test.cc LIBS sparseplan_sim LABELS sim)
sparseplan_test(sim_point_maze_test SOURCES point_maze_test.cc LIBS sparseplan_sim LABELS sim)
sparseplan_test(sim_dataset_test SOURCES dataset_test.cc LIBS sparseplan_sim_data LABELS sim)
sparseplan_test(sim_tasks_test SOURCES tasks_test.cc LIBS sparseplan_sim LABELS sim)
sparseplan_test(sim_experts_test SOURCES experts_test.cc LIBS sparseplan_sim LABELS sim)
sparseplan_test(sim_policy_test SOURCES policy_test.cc LIBS sparseplan_sim LABELS sim)
sparseplan_test(sim_random_test SOURCES random_test.cc LIBS sparseplan_sim LABELS sim)
