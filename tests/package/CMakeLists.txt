# The Debian package (cmake/Package.cmake) and the man pages (man/).
# /usr/bin/python3 scripts; exit code 77 = skipped (a tool missing, or not root
# for the installation test). package.build makes the .debs from this build
# tree (cpack: it needs the whole tree built, as `cmake --build` leaves it);
# the other package tests read them. package.install installs, upgrades,
# removes and purges the package on this machine: CI runs as root on a
# throwaway machine; elsewhere it skips unless run as root, and it never
# touches a sphered package that was installed before it.
set(_py /usr/bin/python3)
set(_work ${CMAKE_CURRENT_BINARY_DIR}/debs)
foreach(case build lintian layout install)
  add_test(NAME package.${case}
    COMMAND ${_py} ${CMAKE_CURRENT_SOURCE_DIR}/test_package.py
            --build-dir ${PROJECT_BINARY_DIR} --source-dir ${PROJECT_SOURCE_DIR} --work ${_work} ${case})
  set_tests_properties(package.${case} PROPERTIES LABELS "package" TIMEOUT 900 SKIP_RETURN_CODE 77)
endforeach()
set_tests_properties(package.build PROPERTIES FIXTURES_SETUP sphered_debs RESOURCE_LOCK sphered_debs_dir)
set_tests_properties(package.lintian package.layout package.install PROPERTIES FIXTURES_REQUIRED sphered_debs)
# dpkg holds one lock per machine; the systemd install test's staging is separate.
set_tests_properties(package.install PROPERTIES RESOURCE_LOCK dpkg)

foreach(case warnings options keys)
  add_test(NAME manpages.${case}
    COMMAND ${_py} ${CMAKE_CURRENT_SOURCE_DIR}/test_manpages.py
            --sphered $<TARGET_FILE:sphered> --calibrate $<TARGET_FILE:sphered-calibrate>
            --source-dir ${PROJECT_SOURCE_DIR} ${case})
  set_tests_properties(manpages.${case} PROPERTIES LABELS "package" TIMEOUT 60 SKIP_RETURN_CODE 77)
endforeach()
