# The layers, bottom up (docs/architecture.md draws them). Each folder defines
# its own layer with sphered_add_layer() and names the layers it may use.
configure_file(${PROJECT_SOURCE_DIR}/include/sphered/version.hpp.in
               ${PROJECT_BINARY_DIR}/include/sphered/version.hpp @ONLY)

add_subdirectory(common)    # Frame, geometry, CameraModel, Measurement, ConfigSection
add_subdirectory(io)        # image folders, JSON Lines
add_subdirectory(targets)   # rigid targets: matching, pose, stable sphere ids
add_subdirectory(measure)   # segment -> zernike -> conic fit -> sphere geometry
add_subdirectory(sim)       # the renderer with exact ground truth
add_subdirectory(registration)  # camera -> robot base registration (solver, pose conventions, config)
add_subdirectory(capture)   # FrameSource backends: aravis | v4l2 | sim | folder
add_subdirectory(annotate)  # drawing a Measurement over its frame (replay, status page)
add_subdirectory(state)     # ResultStore, StatusBoard, MeasurementControl, ErrorCode
add_subdirectory(modbus)    # Modbus TCP server and register map
add_subdirectory(http)      # read-only status page, /status.json, /metrics
add_subdirectory(runtime)   # capture thread -> FrameSlot -> measurement thread -> publish
add_subdirectory(app)       # run_daemon, run_replay, Config and load_config
add_subdirectory(eval)      # the paper's experiments (tools and tests only)
add_subdirectory(calib)     # Zhang calibration (sphered-calibrate and tests only)

# The daemon: main.cpp only parses arguments and hands over to the app layer.
add_executable(sphered main.cpp)
target_link_libraries(sphered PRIVATE sphered::app sphered_warnings)
install(TARGETS sphered RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT daemon)
