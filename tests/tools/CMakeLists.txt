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

# Every program's command-line conventions (cli/): --version prints "<name> <version> (git <describe>)"
# on stdout and exits 0, --help exits 0, an unknown flag exits 2 with a usage message. The list follows the
# options that build each program (some are defined after tests/, so TARGET checks would miss them).
set(cli_programs sparseplan-engine)
if(SPARSEPLAN_BUILD_SERVER)
  list(APPEND cli_programs sparseplan-server sparseplan sparseplan-loadgen sparseplan-misbehave
    sparseplan-batch-scaling)
endif()
if(SPARSEPLAN_BUILD_SIM)
  list(APPEND cli_programs sparseplan-datagen sparseplan-viewer)
endif()
if(SPARSEPLAN_BUILD_SIM AND SPARSEPLAN_BUILD_SERVER)
  list(APPEND cli_programs sparseplan-robot)
  if(SPARSEPLAN_BUILD_BENCH)
    list(APPEND cli_programs sparseplan-eval)
  endif()
endif()
if(SPARSEPLAN_BUILD_TRAINER)
  list(APPEND cli_programs sparseplan-train)
endif()
list(TRANSFORM cli_programs REPLACE "(.+)" "$<TARGET_FILE:\\1>" OUTPUT_VARIABLE cli_program_files)
add_test(NAME cli_conventions_test
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli_conventions_test.py
                 --version ${PROJECT_VERSION} ${cli_program_files})
set_tests_properties(cli_conventions_test PROPERTIES LABELS "tools;cli" TIMEOUT 120
                     ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
