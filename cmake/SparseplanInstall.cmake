# What `cmake --install` puts where (GNUInstallDirs; the .deb of cmake/SparseplanPackaging.cmake holds the
# same tree under /usr):
#
#   bin/                                    the programs listed below
#   lib/libsparseplan_*.a                   the client library (static) and what it links publicly: the
#                                           action queue, the generated protos (Planner, Models, Health,
#                                           Proposer)
#   include/sparseplan/client/*.h           its headers; the one include root is include/sparseplan, so
#   include/sparseplan/sparseplan/v1/*.pb.h   `#include "client/planner_client.h"` and
#   include/sparseplan/sparseplan/proposer/   "sparseplan/v1/planner.pb.h" read as in this repository
#   include/sparseplan/grpc/health/v1/      (the generated grpc.health.v1 stubs the client uses)
#   lib/cmake/sparseplan/                   find_package(sparseplan CONFIG): sparseplan::client, ...
#   lib/pkgconfig/sparseplan.pc             pkg-config --cflags --libs sparseplan
#   share/sparseplan/proto/                 the .proto files (sparseplan/v1, sparseplan/proposer/v1)
#   share/sparseplan/models/, sim/assets/   the default models and MJCF assets, which the installed programs
#                                           find from their own location (cli/installed_data.h)
#
# sparseplan-train links libtorch and is installed only on request: cmake --install <build> --component train.
include(CMakePackageConfigHelpers)

set(SPARSEPLAN_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/sparseplan)
set(SPARSEPLAN_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/sparseplan)
set(SPARSEPLAN_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/sparseplan)

# ---- programs (those this configuration builds) ---------------------------------------------------------
set(installed_programs)
foreach(program sparseplan-server sparseplan sparseplan-robot sparseplan-loadgen sparseplan-datagen
                sparseplan-viewer sparseplan-engine)
  if(TARGET ${program})
    list(APPEND installed_programs ${program})
  endif()
endforeach()
install(TARGETS ${installed_programs} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET sparseplan-train)
  install(TARGETS sparseplan-train RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT train EXCLUDE_FROM_ALL)
endif()

# ---- data the programs look up under share/sparseplan -----------------------------------------------------
install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/ DESTINATION ${SPARSEPLAN_INSTALL_DATADIR}/models)
if(SPARSEPLAN_BUILD_SIM)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/sim/assets/ DESTINATION ${SPARSEPLAN_INSTALL_DATADIR}/sim/assets
    PATTERN "*.py" EXCLUDE)  # make_point_maze.py generates the mazes; the programs read the MJCF only
endif()

# ---- the C++ client: library, headers, protos, CMake package, pkg-config ---------------------------------
if(TARGET sparseplan_client)
  set(client_targets sparseplan_client sparseplan_action_queue sparseplan_proto sparseplan_proposer_proto)
  # Exported as sparseplan::client, sparseplan::action_queue, sparseplan::proto, sparseplan::proposer_proto.
  foreach(target ${client_targets})
    string(REGEX REPLACE "^sparseplan_" "" export_name ${target})
    set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
  endforeach()
  install(TARGETS ${client_targets} EXPORT sparseplanTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    FILE_SET HEADERS DESTINATION ${SPARSEPLAN_INSTALL_INCLUDEDIR})
  install(EXPORT sparseplanTargets NAMESPACE sparseplan:: DESTINATION ${SPARSEPLAN_INSTALL_CMAKEDIR})

  configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/sparseplanConfig.cmake.in
    ${PROJECT_BINARY_DIR}/sparseplanConfig.cmake
    INSTALL_DESTINATION ${SPARSEPLAN_INSTALL_CMAKEDIR}
    PATH_VARS SPARSEPLAN_INSTALL_DATADIR)
  # 0.x: a new minor version may break the API.
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/sparseplanConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/sparseplanConfig.cmake ${PROJECT_BINARY_DIR}/sparseplanConfigVersion.cmake
    DESTINATION ${SPARSEPLAN_INSTALL_CMAKEDIR})

  # The .pc locates the prefix from its own folder, so the tree works wherever it is installed
  # (cmake --install --prefix ..., the .deb's /usr).
  file(RELATIVE_PATH SPARSEPLAN_PC_TO_PREFIX ${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
  string(REGEX REPLACE "/$" "" SPARSEPLAN_PC_TO_PREFIX "${SPARSEPLAN_PC_TO_PREFIX}")
  configure_file(${CMAKE_CURRENT_LIST_DIR}/sparseplan.pc.in ${PROJECT_BINARY_DIR}/sparseplan.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/sparseplan.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

  install(DIRECTORY ${PROJECT_SOURCE_DIR}/proto/sparseplan ${PROJECT_SOURCE_DIR}/client/proto/sparseplan
    DESTINATION ${SPARSEPLAN_INSTALL_DATADIR}/proto FILES_MATCHING PATTERN "*.proto")
endif()
