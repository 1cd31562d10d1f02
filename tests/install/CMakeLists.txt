# tests/install: the installed tree and the .deb checked from outside the source tree (install_test.py).
# Both install what the build made, so they need every installed program built (a full build).
#   install_consumer_test  cmake --install into a temporary prefix, pkg-config, tests/install/consumer
#                          built with find_package(sparseplan), run against the installed server
#   install_deb_test       cpack -G DEB: Depends from dpkg-shlibdeps, the package's contents
# Label `install` (ctest -L install): about a minute each on 2 cores.
set(install_test_args
  --build ${PROJECT_BINARY_DIR} --source ${PROJECT_SOURCE_DIR} --version ${PROJECT_VERSION}
  --libdir ${CMAKE_INSTALL_LIBDIR} --cmake ${CMAKE_COMMAND} --cpack ${CMAKE_CPACK_COMMAND})
add_test(NAME install_consumer_test
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/install_test.py consumer ${install_test_args})
add_test(NAME install_deb_test
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/install_test.py deb ${install_test_args})
set_tests_properties(install_consumer_test install_deb_test PROPERTIES
  LABELS install TIMEOUT 300 ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
