calibration:
  camera_matrix: [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]]
  image_size: [65535, 65535]
sphere:
  radius_mm: 10
camera:
  backend: sim
