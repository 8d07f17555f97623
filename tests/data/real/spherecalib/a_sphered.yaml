# sphered on the SphereCalib frames of viewpoint A (see SOURCE: camera C1 of the origin): a matte ball of
# radius ~300 mm (not published exactly) on a chair in a hall, 6-8 m away.
#   sphered --config tests/data/real/spherecalib/a_sphered.yaml --replay DIR
calibration_file: a_calibration.yaml
sphere:
  radius_mm: 300
  expected_count: 1
  expected_range_mm: [4000, 12000]
  # The ball is an inflated exercise ball: its silhouette is an ellipse only to
  # ~0.5-0.9 px RMS and its axes match a sphere's to ~1 % of its 150-260 px
  # radius (residuals vary smoothly with the angle: shape, not noise). The
  # plausibility gates are set for that target, not for a precision sphere.
  max_shape_error_px: 3.0
  # At 5-7 m a 300 mm ball's range is uncertain by 3-10 mm from the fit's
  # residuals alone; its shape adds more, and the split-arc check (the two
  # halves of the rim it is measured on, solved apart, disagree by ~1 % of the
  # range: docs/accuracy.md) widens the 3D 1 sigma to 40-70 mm. The tolerance
  # of this hall-sized scene with an exercise ball, not of a precision cell
  # (default 1 mm).
  max_sigma_mm: 100
fit:
  max_rms_px: 1.2
