# CPACK_PRE_BUILD_SCRIPTS hook (cmake/Package.cmake): runs after CPack's
# staging install, before the .deb is assembled, with the CPACK_* variables of
# the package being built (including `cpack -D` overrides such as
# CPACK_DEBIAN_PACKAGE_RELEASE). Debian wants /usr/share/doc/<pkg>/
# changelog.Debian.gz whose first entry is the package's version; the
# project's history itself is in git.
set(_version "${CPACK_PACKAGE_VERSION}")
if(CPACK_DEBIAN_PACKAGE_RELEASE)
  string(APPEND _version "-${CPACK_DEBIAN_PACKAGE_RELEASE}")
endif()
string(TIMESTAMP _date "%a, %d %b %Y %H:%M:%S +0000" UTC)
set(_text "sphered (${_version}) unstable; urgency=medium

  * Built from the sphered source tree with CPack (cmake/Package.cmake).
    Upstream changes are recorded in the project's git history.

 -- ${CPACK_PACKAGE_CONTACT}  ${_date}
")
# CPACK_SET_DESTDIR: the staging tree is the temporary directory itself.
set(_doc "${CPACK_TEMPORARY_DIRECTORY}${CPACK_PACKAGING_INSTALL_PREFIX}/share/doc/${CPACK_PACKAGE_NAME}")
if(NOT IS_DIRECTORY "${_doc}")
  message(FATAL_ERROR "DebChangelog.cmake: no ${_doc} in the staging tree")
endif()
file(WRITE "${_doc}/changelog.Debian" "${_text}")
execute_process(COMMAND gzip -9nf "${_doc}/changelog.Debian" RESULT_VARIABLE _rc)
if(NOT _rc EQUAL 0)
  message(FATAL_ERROR "DebChangelog.cmake: gzip failed (${_rc})")
endif()
file(CHMOD "${_doc}/changelog.Debian.gz" PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
