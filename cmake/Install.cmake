# `cmake --install` layout of the daemon (the binary itself is installed by
# src/CMakeLists.txt):
#   ${SPHERED_CONFIG_DIR}/sphered.yaml             default config (real camera)
#   <prefix>/share/sphered/sphered-sim.yaml        the simulator demo config
#   <prefix>/lib/systemd/system/sphered.service    the unit (paths rewritten for this prefix)
#   <prefix>/lib/sysusers.d/sphered.conf           the service's system user
#   <prefix>/lib/sysctl.d/60-sphered.conf          net.core.rmem_max for GigE streams
#   <prefix>/lib/udev/rules.d/70-sphered-u3v.rules USB3 Vision device access
# Packages use -DCMAKE_INSTALL_PREFIX=/usr and DESTDIR=<staging dir>.
set(SPHERED_CONFIG_DIR "/etc/sphered" CACHE PATH "Where the default configuration is installed (absolute)")
set(SPHERED_SYSTEMD_UNIT_DIR "lib/systemd/system" CACHE STRING "systemd unit directory (relative = under the prefix)")
set(SPHERED_SYSUSERS_DIR "lib/sysusers.d" CACHE STRING "sysusers.d directory (relative = under the prefix)")
set(SPHERED_SYSCTL_DIR "lib/sysctl.d" CACHE STRING "sysctl.d directory (relative = under the prefix)")
set(SPHERED_UDEV_RULES_DIR "lib/udev/rules.d" CACHE STRING "udev rules directory (relative = under the prefix)")

# The shipped unit names /usr/bin/sphered and /etc/sphered/; point it at this build's install paths.
set(_unit_src ${PROJECT_SOURCE_DIR}/systemd/sphered.service)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_unit_src})
file(READ ${_unit_src} _unit)
string(REPLACE "/usr/bin/sphered" "${CMAKE_INSTALL_FULL_BINDIR}/sphered" _unit "${_unit}")
string(REPLACE "/etc/sphered/" "${SPHERED_CONFIG_DIR}/" _unit "${_unit}")
string(REPLACE "/usr/share/doc/sphered/" "${CMAKE_INSTALL_FULL_DOCDIR}/" _unit "${_unit}")
file(CONFIGURE OUTPUT ${PROJECT_BINARY_DIR}/systemd/sphered.service CONTENT "${_unit}")

install(FILES config/sphered.yaml DESTINATION ${SPHERED_CONFIG_DIR} COMPONENT daemon)
install(FILES config/sphered-sim.yaml DESTINATION ${CMAKE_INSTALL_DATADIR}/sphered COMPONENT daemon)
install(FILES ${PROJECT_BINARY_DIR}/systemd/sphered.service DESTINATION ${SPHERED_SYSTEMD_UNIT_DIR} COMPONENT daemon)
install(FILES systemd/sphered.sysusers DESTINATION ${SPHERED_SYSUSERS_DIR} RENAME sphered.conf COMPONENT daemon)
install(FILES systemd/60-sphered.sysctl DESTINATION ${SPHERED_SYSCTL_DIR} RENAME 60-sphered.conf COMPONENT daemon)
install(FILES systemd/70-sphered-u3v.rules DESTINATION ${SPHERED_UDEV_RULES_DIR} COMPONENT daemon)
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT daemon OPTIONAL)
