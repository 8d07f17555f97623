# Rigid targets and stable sphere ids (issue #12): pure 3D geometry on the
# measured sphere centres, no image. Below measure: Pipeline::measure ends
# with the Identifier, so every consumer of a Measurement (replay, daemon,
# Modbus, the registration) sees the same ids and poses.
sphered_add_layer(targets
  SOURCES target_spec.cpp     # targets: config, start-up checks (ambiguity)
          target_match.cpp    # which measured sphere is which, by mutual distances
          target_pose.cpp     # Umeyama start, weighted Gauss-Newton, covariance, outliers, scale error
          identify.cpp        # per frame: target ids, continuity ids, distances by id
  DEPENDS common)
