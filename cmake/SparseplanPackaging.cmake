# CPack: one Debian package of the install tree (cmake/SparseplanInstall.cmake) under /usr.
#
#   cd build/release && cpack -G DEB        # -> sparseplan_0.1.0_amd64.deb
#
# Its Depends field comes from dpkg-shlibdeps (dpkg-dev) over the packaged binaries: exactly the Debian
# packages that own the shared libraries they link, with the versions they need; nothing is listed by
# hand. The -dev packages an outside C++ build of the client needs are Suggests. deploy/Dockerfile
# installs this package in its runtime stage.
set(CPACK_PACKAGE_NAME sparseplan)
set(CPACK_PACKAGE_VENDOR sparseplan)
set(CPACK_PACKAGE_CONTACT "sparseplan maintainers <sparseplan@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
  "World-model planning server for robots (sparse imagination), robot clients and C++ client library")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)

set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # sparseplan_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_SUGGESTS
  "libgrpc++-dev, libprotobuf-dev, libabsl-dev, nlohmann-json3-dev, libopencv-dev, pkg-config")

include(CPack)
