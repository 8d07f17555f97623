calibration:
  camera_matrix: [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]]
  image_size: [320, 240]
sphere:
  radius_mm: 14
  radius_mm: -3
