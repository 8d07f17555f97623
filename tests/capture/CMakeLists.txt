# Capture backends: config parsing, sim, folder, and the V4L2 loop against a
# scripted driver (plus a real-device test that runs when
# SPHERED_TEST_V4L2_DEVICE names a device and is skipped otherwise).
sphered_add_test(test_capture
  SOURCES test_camera_config.cpp test_sim_source.cpp test_folder_source.cpp
  LAYERS capture app LABELS unit TIMEOUT 60)

if(SPHERED_HAVE_V4L2)
  sphered_add_test(test_v4l2
    SOURCES test_v4l2_source.cpp test_v4l2_device.cpp
    LAYERS capture LABELS unit TIMEOUT 60)
endif()

if(SPHERED_WITH_ARAVIS)
  add_subdirectory(aravis)
endif()
