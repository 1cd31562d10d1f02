# PyTorch reference parity: make_reference.py writes a random-weight bundle plus inputs and expected
# outputs (a ctest fixture); reference_parity_test compares the engine against them.
add_executable(reference_parity_test reference_parity_test.cc)
target_link_libraries(reference_parity_test PRIVATE sparseplan_core GTest::gtest)
target_include_directories(reference_parity_test PRIVATE ${PROJECT_SOURCE_DIR})

add_test(NAME reference_selfcheck
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_reference_selfcheck.py)

foreach(preset tiny tiny_dinov2)
  set(dir ${CMAKE_CURRENT_BINARY_DIR}/${preset})
  add_test(NAME reference_generate_${preset}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/make_reference.py --preset ${preset} --out ${dir})
  set_tests_properties(reference_generate_${preset} PROPERTIES FIXTURES_SETUP reference_${preset})
  add_test(NAME reference_parity_${preset} COMMAND reference_parity_test ${dir})
  set_tests_properties(reference_parity_${preset} PROPERTIES FIXTURES_REQUIRED reference_${preset})
endforeach()

# Weights stored as F16 exercise the loader's conversion; expected outputs come from the rounded weights.
set(dir ${CMAKE_CURRENT_BINARY_DIR}/tiny_fp16)
add_test(NAME reference_generate_tiny_fp16
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/make_reference.py --preset tiny --fp16 --seed 3 --out ${dir})
set_tests_properties(reference_generate_tiny_fp16 PROPERTIES FIXTURES_SETUP reference_tiny_fp16)
add_test(NAME reference_parity_tiny_fp16 COMMAND reference_parity_test ${dir})
set_tests_properties(reference_parity_tiny_fp16 PROPERTIES FIXTURES_REQUIRED reference_tiny_fp16)
