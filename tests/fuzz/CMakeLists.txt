# tests/fuzz: libFuzzer targets (tests/fuzz/run_fuzzers.sh drives them). libFuzzer ships with clang only.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(WARNING "SPARSEPLAN_BUILD_FUZZ needs clang (the fuzz preset uses clang++-14); skipping fuzz targets")
  return()
endif()

# Coverage instrumentation in the library under test, so libFuzzer is guided by the parser's branches; the
# fuzzer runtime itself (main) is linked only into the fuzz executables.
target_compile_options(sparseplan_io PRIVATE -fsanitize=fuzzer-no-link)

function(sparseplan_fuzz name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

sparseplan_fuzz(safetensors_fuzz SOURCES safetensors_fuzz.cc LIBS sparseplan_io)

# The request handlers (server/request_decoder.h, PlannerCore) on an in-process tiny model. The server's
# transport-neutral library (they are all in it) gets coverage instrumentation like sparseplan_io above.
if(TARGET sparseplan_server_core)
  target_compile_options(sparseplan_server_core PRIVATE -fsanitize=fuzzer-no-link)
  sparseplan_fuzz(request_fuzz SOURCES request_fuzz.cc LIBS sparseplan_server_core)
endif()
