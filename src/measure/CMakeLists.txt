# The measurement: pure functions of a frame, no I/O, one Pipeline per thread.
sphered_add_layer(measure
  SOURCES segment.cpp         # stage 1: blobs and boundary bands
          zernike.cpp         # stage 2: sub-pixel edges (classic and improved Zernike)
          conic_fit.cpp       # stage 4: double-precision direct ellipse fit, outlier rejection
          profile_refine.cpp  # stage 4b: silhouette position from the pooled radial profile
          arc_select.cpp      # stage 4c: partial occlusion, the free arc
          sphere.cpp          # stages 5-6: eccentricity correction, 3D centre
          uncertainty.cpp     # per-sphere 1 sigma through the sphere geometry
          pipeline.cpp        # the stages wired together
  DEPENDS common)
