# tests/docs: the README's "Calling the server" commands, run as written against a real server (the CLI
# and curl; the Python client's example is run by python/'s tests).
find_program(CURL_PROGRAM curl)
if(CURL_PROGRAM)
  add_test(NAME docs_readme_examples_test
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/readme_examples_test.py
      --repo ${PROJECT_SOURCE_DIR} --build ${PROJECT_BINARY_DIR})
  set_tests_properties(docs_readme_examples_test PROPERTIES TIMEOUT 180 LABELS "docs;e2e")
else()
  message(STATUS "tests/docs: curl missing; skipping docs_readme_examples_test")
endif()
