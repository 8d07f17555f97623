calibration:
  camera_matrix: [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]]
  dist_coeffs: [-1.5, 0, 0, 0, 0]
  image_size: [320, 240]
sphere:
  radius_mm: 10
