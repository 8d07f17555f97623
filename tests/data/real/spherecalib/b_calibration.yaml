# Viewpoint B = camera C2 of SphereCalib example 3 (see SOURCE): pinhole intrinsics as published
# (fu, fv, u0, v0 in examples/example3/input3C2.mat), principal point moved from
# MATLAB's 1-based to OpenCV's 0-based pixel coordinates (u0 - 1, v0 - 1).
# No distortion coefficients are published: zero.
camera_matrix: [[4548.39599417, 0, 703.21566631], [0, 4544.40781968, 609.2315252], [0, 0, 1]]
dist_coeffs: [0, 0, 0, 0, 0]
image_size: [1280, 1024]
