# sphered-register: camera -> robot base registration from a pose file and the
# sphere measurements (JSON Lines, or a frames folder measured here through
# the app layer). The solver is the registration layer, so tests call it directly.
find_package(nlohmann_json 3 REQUIRED)
add_executable(sphered-register main.cpp)
target_link_libraries(sphered-register PRIVATE sphered::registration sphered::app nlohmann_json::nlohmann_json
                      sphered_warnings)
install(TARGETS sphered-register RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT daemon)
