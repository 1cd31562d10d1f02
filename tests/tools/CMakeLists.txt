# tools/dinowm_export: the DINO-WM / SI checkpoint exporter, run on synthetic checkpoints with the real key
# names and shapes; every bundle it writes must also load in sparseplan-engine (`inspect`).
# test_export_dinowm.py: the exports that must work; test_export_dinowm_errors.py: inconsistent or damaged
# inputs and --help; test_dinowm_hydra_config.py: the hydra.yaml reader (shared code: export_test_base.py,
# dinowm_synthetic.py).
add_test(NAME tools_export_dinowm
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_export_dinowm.py
                 --engine $<TARGET_FILE:sparseplan-engine>)
add_test(NAME tools_export_dinowm_errors
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_export_dinowm_errors.py
                 --engine $<TARGET_FILE:sparseplan-engine>)
add_test(NAME tools_dinowm_hydra_config
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_dinowm_hydra_config.py)
set_tests_properties(tools_export_dinowm tools_export_dinowm_errors tools_dinowm_hydra_config
                     PROPERTIES LABELS tools TIMEOUT 300 ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
