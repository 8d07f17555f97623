# `cmake --install` layout of the daemon (component `daemon`, which is also
# what the Debian package ships; see cmake/Package.cmake):
#   <prefix>/bin/sphered, sphered-calibrate        (src/, tools/sphered-calibrate/)
#   ${SPHERED_CONFIG_DIR}/sphered.yaml             default config (real camera); never overwritten once edited
#   <prefix>/share/sphered/sphered-sim.yaml        the simulator demo config
#   <prefix>/lib/systemd/system/sphered.service    the unit (paths rewritten for this prefix)
#   <prefix>/lib/sysusers.d/sphered.conf           the service's system user
#   <prefix>/lib/tmpfiles.d/sphered.conf           its state and log folders
#   <prefix>/lib/sysctl.d/60-sphered.conf          net.core.rmem_max for GigE streams
#   <prefix>/lib/udev/rules.d/70-sphered-u3v.rules USB3 Vision device access
#   <prefix>/share/man/man{1,5}/                   sphered(1), sphered-calibrate(1), sphered.yaml(5)
#   <prefix>/share/doc/sphered/                    README.md, docs/ (as in the repository), copyright
# Packages use -DCMAKE_INSTALL_PREFIX=/usr and DESTDIR=<staging dir>.
set(SPHERED_CONFIG_DIR "/etc/sphered" CACHE PATH "Where the default configuration is installed (absolute)")
set(SPHERED_SYSTEMD_UNIT_DIR "lib/systemd/system" CACHE STRING "systemd unit directory (relative = under the prefix)")
set(SPHERED_SYSUSERS_DIR "lib/sysusers.d" CACHE STRING "sysusers.d directory (relative = under the prefix)")
set(SPHERED_TMPFILES_DIR "lib/tmpfiles.d" CACHE STRING "tmpfiles.d directory (relative = under the prefix)")
set(SPHERED_SYSCTL_DIR "lib/sysctl.d" CACHE STRING "sysctl.d directory (relative = under the prefix)")
set(SPHERED_UDEV_RULES_DIR "lib/udev/rules.d" CACHE STRING "udev rules directory (relative = under the prefix)")

# The shipped unit names /usr/bin/sphered, /etc/sphered/ and /usr/share/doc/sphered/.
# It is rewritten when it is installed, not when CMake configures: CPack
# installs a /usr/local build tree with CMAKE_INSTALL_PREFIX=/usr, and so does
# `cmake --install build --prefix P`.
set(_unit_src ${PROJECT_SOURCE_DIR}/systemd/sphered.service)
install(CODE "
  set(_prefix \"\${CMAKE_INSTALL_PREFIX}\")
  file(READ \"${_unit_src}\" _unit)
  string(REPLACE \"/usr/bin/sphered\" \"\${_prefix}/${CMAKE_INSTALL_BINDIR}/sphered\" _unit \"\${_unit}\")
  string(REPLACE \"/etc/sphered/\" \"${SPHERED_CONFIG_DIR}/\" _unit \"\${_unit}\")
  string(REPLACE \"/usr/share/doc/sphered/\" \"\${_prefix}/${CMAKE_INSTALL_DOCDIR}/\" _unit \"\${_unit}\")
  # One staging file per destination: concurrent installs (ctest -j) must not copy each other's text.
  string(MD5 _key \"\$ENV{DESTDIR}|\${_prefix}\")
  set(_staged \"${PROJECT_BINARY_DIR}/systemd/install/\${_key}/sphered.service\")
  file(WRITE \"\${_staged}\" \"\${_unit}\")
  set(_dir \"${SPHERED_SYSTEMD_UNIT_DIR}\")
  if(NOT IS_ABSOLUTE \"\${_dir}\")
    set(_dir \"\${_prefix}/\${_dir}\")
  endif()
  file(INSTALL DESTINATION \"\${_dir}\" TYPE FILE PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ
       FILES \"\${_staged}\")
" COMPONENT daemon)

# /etc/sphered/sphered.yaml is the administrator's file once installed: a
# second `cmake --install` keeps an edited copy and puts the shipped one beside
# it as sphered.yaml.new (the package manager's conffile handling does the same
# for the .deb). An unedited copy (same text as shipped) is simply updated.
set(_conf_src ${PROJECT_SOURCE_DIR}/config/sphered.yaml)
install(CODE "
  set(_dst \"\$ENV{DESTDIR}${SPHERED_CONFIG_DIR}/sphered.yaml\")
  set(_name sphered.yaml)
  if(EXISTS \"\${_dst}\")
    file(SHA256 \"\${_dst}\" _have)
    file(SHA256 \"${_conf_src}\" _ship)
    if(NOT _have STREQUAL _ship)
      set(_name sphered.yaml.new)
      message(STATUS \"Kept: \${_dst} (edited); the shipped version is ${SPHERED_CONFIG_DIR}/sphered.yaml.new\")
    endif()
  endif()
  file(INSTALL DESTINATION \"${SPHERED_CONFIG_DIR}\" TYPE FILE RENAME \"\${_name}\"
       PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ FILES \"${_conf_src}\")
" COMPONENT daemon)

install(FILES config/sphered-sim.yaml DESTINATION ${CMAKE_INSTALL_DATADIR}/sphered COMPONENT daemon)
install(FILES systemd/sphered.sysusers DESTINATION ${SPHERED_SYSUSERS_DIR} RENAME sphered.conf COMPONENT daemon)
install(FILES systemd/sphered.tmpfiles DESTINATION ${SPHERED_TMPFILES_DIR} RENAME sphered.conf COMPONENT daemon)
install(FILES systemd/60-sphered.sysctl DESTINATION ${SPHERED_SYSCTL_DIR} RENAME 60-sphered.conf COMPONENT daemon)
install(FILES systemd/70-sphered-u3v.rules DESTINATION ${SPHERED_UDEV_RULES_DIR} COMPONENT daemon)

# Man pages, written in man(7) roff (man/); gzip -9n at build time so the
# installed pages are what Debian expects (compressed, no time stamp).
set(_man_pages sphered.1 sphered-calibrate.1 sphered.yaml.5)
set(_man_gz)
foreach(page IN LISTS _man_pages)
  set(_gz ${PROJECT_BINARY_DIR}/man/${page}.gz)
  add_custom_command(OUTPUT ${_gz}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/man
    COMMAND sh -c "gzip -9nc \"$1\" > \"$2\"" sh ${PROJECT_SOURCE_DIR}/man/${page} ${_gz}
    DEPENDS ${PROJECT_SOURCE_DIR}/man/${page}
    COMMENT "Compressing man page ${page}" VERBATIM)
  list(APPEND _man_gz ${_gz})
  string(REGEX REPLACE "^.*\\.([0-9])$" "\\1" _section ${page})
  install(FILES ${_gz} DESTINATION ${CMAKE_INSTALL_MANDIR}/man${_section} COMPONENT daemon)
endforeach()
add_custom_target(sphered_man ALL DEPENDS ${_man_gz})

# Documentation: the README and every page under docs/, in the repository's
# layout so the README's links work (new pages are picked up when CMake re-runs), and the copyright file Debian requires in every package.
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT daemon OPTIONAL)
install(DIRECTORY docs DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT daemon
        FILES_MATCHING PATTERN "*.md" PATTERN "*.png")
install(FILES packaging/deb/copyright DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT daemon)
