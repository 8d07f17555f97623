# Viewpoint A = camera C1 of SphereCalib example 3 (see SOURCE): pinhole intrinsics as published
# (fu, fv, u0, v0 in examples/example3/input3C1.mat), principal point moved from
# MATLAB's 1-based to OpenCV's 0-based pixel coordinates (u0 - 1, v0 - 1).
# No distortion coefficients are published: zero.
camera_matrix: [[4531.30997046, 0, 657.85523905], [0, 4528.79588913, 618.00512588], [0, 0, 1]]
dist_coeffs: [0, 0, 0, 0, 0]
image_size: [1280, 1024]
