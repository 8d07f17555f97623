# sphered on the camera simulator: the README's demo.
#   sphered --config config/sphered-sim.yaml
# renders three reference spheres (one circling) with noise and blur, measures
# every frame and prints one JSON line per result on stdout (logs on stderr).
# The simulator's ground truth goes to camera.sim.truth_jsonl when set.

calibration:                 # the calibration the simulator renders with and sphered measures with
  camera_matrix: [[2303.012, 0, 1344.870], [0, 2303.633, 1010.973], [0, 0, 1]]
  dist_coeffs: [-0.123, 0.132, -0.000382, -0.000755, 0.027]
  image_size: [2592, 1944]

sphere:
  radius_mm: 14.0
  expected_count: 3

camera:
  backend: sim
  fps: 5                     # frames per second the simulator delivers (paced on CLOCK_MONOTONIC);
                             # a 5 MP frame takes the renderer tens of ms: more fps needs a free core
  frame_timeout_ms: 2000
  reopen_after_ms: 5000
  sim:
    # image_size: [2592, 1944]   # default: calibration.image_size
    # calibration: {...}         # render with another calibration than the one measured with
    look: bright             # bright (flat, bright on dark) | backlit (dark on bright) | lambert (shaded)
    background: 20           # grey levels
    foreground: 200
    blur_sigma_px: 0.8       # Gaussian PSF sigma
    noise_sigma: 2.0         # Gaussian noise, grey levels
    salt_pepper: 0.0         # fraction of impulse-noise pixels
    seed: 1                  # same seed, same frames
    supersample: 8           # per-axis samples in boundary pixels (accuracy vs render time)
    radius_mm: 14.0          # default radius of the spheres below (default: sphere.radius_mm)
    spheres:                 # centres in mm, camera frame: x right, y down, z forward
      - center_mm: [-120, -40, 600]
      - center_mm: [0, 30, 620]
      - center_mm: [110, -10, 580]
        radius_mm: 14.0
    motion:
      kind: circular         # static | linear | circular (same motion for every sphere)
      radius_mm: 20          # circular: path radius in the x-y plane
      period_s: 20           # circular: one turn
      # velocity_mm_s: [10, 0, 0]   # linear
      # travel_mm: 30                # linear: bounce within +-travel (0 = unbounded)
    truth_jsonl: ""          # ground truth per frame as JSON Lines ("" = off)

modbus:
  enabled: false             # true to serve the PLC register map on 127.0.0.1:1502

http:                        # the read-only status page: open http://127.0.0.1:8080/
  enabled: true
  listen: 127.0.0.1          # loopback only (README "Status page"): use an ssh tunnel from another machine
  port: 8080

output:
  jsonl: "-"                 # one JSON line per result on stdout
  stats_interval_s: 10

log_level: info
