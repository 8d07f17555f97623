# The Debian package, built by CPack from this build tree:
#   cmake --build build && (cd build && cpack -G DEB)   ->  sphered_<version>-<rev>_<arch>.deb
#                                                          sphered-dbgsym_<version>-<rev>_<arch>.ddeb
# What it ships is the `daemon` install component (cmake/Install.cmake), with
# prefix /usr. Why CPack and not a debian/ folder, and what lintian says about
# the result: docs/packaging.md. tests/package/ builds, checks, installs,
# upgrades and purges it.
set(SPHERED_DEB_RELEASE "1" CACHE STRING "Debian revision of the package (sphered_<version>-<revision>_<arch>.deb)")
set(SPHERED_DEB_MAINTAINER "sphered developers <sphered-devel@example.org>"
    CACHE STRING "Maintainer field of the Debian package")
if(NOT SPHERED_CONFIG_DIR STREQUAL "/etc/sphered")
  message(WARNING "SPHERED_CONFIG_DIR is ${SPHERED_CONFIG_DIR}: the .deb's conffiles and maintainer scripts "
                  "(packaging/deb/) name /etc/sphered")
endif()

# The shipped programs are linked with full RELRO (-z now: every symbol bound at
# start, the GOT read-only afterwards), as Debian's hardening flags would; the
# daemon faces the network. Link-time only: the code is the same.
foreach(_t sphered sphered-calibrate)
  if(TARGET ${_t})
    target_link_options(${_t} PRIVATE LINKER:-z,relro,-z,now)
  endif()
endforeach()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME sphered)
set(CPACK_PACKAGE_VENDOR "sphered project")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "${SPHERED_DEB_MAINTAINER}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "sphere-target measurement daemon for robot cells")
set(CPACK_PACKAGE_DESCRIPTION
"sphered measures reference spheres with one calibrated industrial camera
(GigE Vision or USB3 Vision through Aravis, or V4L2): sub-pixel silhouette
edges, an ellipse fit, the eccentricity correction to the true projected
sphere centre, and the 3D sphere centres and their distances in millimetres.
The results are served to a PLC or robot controller over Modbus TCP and can
be written as JSON Lines. It runs as a hardened systemd service; the package
also ships sphered-calibrate (camera calibration from checkerboard views) and
a simulator configuration for trying it without a camera.")

# CPack installs the build tree with DESTDIR=<staging> CMAKE_INSTALL_PREFIX=/usr;
# without SET_DESTDIR the absolute /etc/sphered would go to the real /etc.
set(CPACK_SET_DESTDIR ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_PREFIX /usr)            # the prefix of the SET_DESTDIR install
set(CPACK_INSTALL_CMAKE_PROJECTS "${PROJECT_BINARY_DIR};${PROJECT_NAME};daemon;/")
set(CPACK_PACKAGE_FILE_NAME sphered)   # overridden by DEB-DEFAULT below; names the staging folder
set(CPACK_PRE_BUILD_SCRIPTS ${PROJECT_SOURCE_DIR}/cmake/DebChangelog.cmake)

set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)   # <name>_<version>-<release>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_RELEASE ${SPHERED_DEB_RELEASE})
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# Depends: from the ELF files' NEEDED libraries (dpkg-shlibdeps), never by hand.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# Tools the bring-up guide uses; not needed to run.
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "aravis-tools-cli, aravis-tools, mbpoll")
# Debug symbols go to sphered-dbgsym (.ddeb, /usr/lib/debug/.build-id/), the
# shipped binaries are stripped (objcopy --strip-unneeded, with a debuglink).
# CPackDeb splits only files that are not stripped yet, so CPACK_STRIP_FILES
# stays off; a package built with -D CPACK_DEBIAN_DEBUGINFO_PACKAGE=OFF must
# pass -D CPACK_STRIP_FILES=ON instead (tests/package/test_package.py does).
set(CPACK_DEBIAN_DEBUGINFO_PACKAGE ON)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/packaging/deb/conffiles
    ${PROJECT_SOURCE_DIR}/packaging/deb/postinst
    ${PROJECT_SOURCE_DIR}/packaging/deb/prerm
    ${PROJECT_SOURCE_DIR}/packaging/deb/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)   # scripts 0755, other control files 0644

include(CPack)
