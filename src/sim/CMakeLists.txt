# The simulator's renderer: frames with exact ground truth (checking only).
sphered_add_layer(sim
  SOURCES renderer.cpp       # spheres and plain ellipses with exact ground truth
          checkerboard.cpp   # calibration boards at known poses
          target_scene.cpp   # rigid targets at a pose, reflection blobs
          clutter.cpp        # cluttered cells: brick wall, bright floor, the sphere's support
  DEPENDS common)
