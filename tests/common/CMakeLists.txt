sphered_add_test(test_camera_model SOURCES test_camera_model.cpp LAYERS common sim LABELS unit)
