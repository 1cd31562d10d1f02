# tools/dinowm_export: the DINO-WM / SI checkpoint exporter, run on synthetic checkpoints with the real key
# names and shapes; every bundle it writes must also load in sparseplan-engine (`inspect`).
add_test(NAME tools_export_dinowm
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_export_dinowm.py
                 --engine $<TARGET_FILE:sparseplan-engine>)
set_tests_properties(tools_export_dinowm PROPERTIES LABELS tools TIMEOUT 300
                     ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
