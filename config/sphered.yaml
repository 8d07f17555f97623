# sphered configuration for a real camera (installed as /etc/sphered/sphered.yaml).
# Every key is validated at start-up: an unknown key, a wrong type or a value
# out of range stops sphered with a message naming the key (exit code 2).
# Check an edited file with:  sphered --config /etc/sphered/sphered.yaml --check-config

# --- Calibration -------------------------------------------------------------
# The intrinsics of YOUR camera + lens. There is deliberately no example here:
# numbers of another camera would pass every check and measure wrongly. Until
# calibration.yaml exists, --check-config and the service refuse to start and
# say so. Make it from 20-30 checkerboard views (sphered-calibrate(1),
# /usr/share/doc/sphered/calibration.md), e.g. for 11 x 8 squares of 10 mm:
#   sphered-calibrate --images DIR --board 10x7 --square-mm 10 --output /etc/sphered/calibration.yaml
# A relative path is relative to this file. Inline values (calibration:
# camera_matrix / dist_coeffs / image_size, see sphered.yaml(5)) work too,
# instead of calibration_file, never together with it.
calibration_file: calibration.yaml

# --- Reference spheres (segmentation.*, edges.*, fit.*, geometry.*: see README "Configuration") ---
sphere:
  radius_mm: 14.0            # required: the spheres' true radius
  expected_count: 0          # spheres the cell should see (0 = any); fewer -> error code 2

# --- Camera ----------------------------------------------------------------------
camera:
  backend: aravis            # aravis (GigE Vision / USB3 Vision) | v4l2 | sim | folder
  device: ""                 # aravis: device id, serial or IP ("" = first camera found); v4l2: /dev/videoN
  # roi: [0, 0, 2592, 1944]  # [x, y, width, height]; width/height 0 = full sensor
  exposure_us: 10000
  gain_db: 0
  frame_rate_hz: 25          # free-run rate (default: camera.fps)
  trigger: free_run          # free_run | software | line
  trigger_line: Line0        # with trigger: line
  buffer_count: 8            # stream buffers
  pixel_format: auto         # v4l2 only: auto | GREY | YUYV | UYVY | NV12 | NV21 | YU12 | YV12 | BA81 | GBRG | GRBG | RGGB
  gige:
    packet_size: 0           # 0 = negotiate the largest the path allows (jumbo frames if enabled)
    packet_timeout_ms: 20
    frame_retention_ms: 200
    socket_buffer_bytes: 0   # 0 = auto (raise net.core.rmem_max: the shipped sysctl.d file does)
    packet_resend: true      # ask the camera to resend lost stream packets
  frame_timeout_ms: 2000     # no frame for this long: error "frame_timeout" (camera_lost if disconnected)
  reopen_after_ms: 5000      # stalled this long: close and reopen the camera
  reconnect_backoff_max_ms: 10000

# --- Rigid targets (optional; docs/targets.md, sphered.yaml(5) TARGETS) --------
# Spheres on one rigid body: identified by the geometry, given a pose, and a
# calibration self-check against the known distances (Modbus status bit 14).
# Every inter-sphere distance must differ from the others by several mm.
# Teach one from saved frames:  sphered --teach-target plate --replay DIR
#targets:
#  - name: plate
#    spheres: [[0, 0, 0], [83, 0, 0], [20, 62, 0], [50, 25, 40]]   # mm, target coordinates
#    max_scale_error_ppm: 1000

# --- Modbus TCP (the PLC's view; register map in docs/modbus.md) --------------
modbus:
  enabled: true
  # Bring-up (docs/bring-up.md, step 9): loopback only until the cell
  # network is known, so a fresh install is not a switch any host can flip.
  # For the PLC: bind the cell-network NIC's own address (not 0.0.0.0) and
  # name the PLC in allow and write_allow.
  listen: 127.0.0.1          # e.g. 192.168.10.5 (this PC on the cell network)
  port: 1502                 # below 1024 needs CAP_NET_BIND_SERVICE (see sphered.service)
  # allow: [192.168.10.20]   # clients allowed to connect (default: everyone who reaches listen)
  # write_allow: [192.168.10.20]  # clients allowed to write: trigger, offline (default: loopback only)
  # plc_watchdog_ms: 0       # PLC heartbeat timeout (0 = off)

# --- Output ----------------------------------------------------------------------
output:
  jsonl: ""                  # JSON Lines per result: "" = off, "-" = stdout, or a path
                             # (the service may write under /var/log/sphered/)
  stats_interval_s: 60       # counters, fps, CPU, RSS and latency at info level (0 = only at exit)
  jsonl_max_mb: 100          # rotate output.jsonl to .1, .2, ... beyond this size (0 = never)
  jsonl_keep: 5              # rotated files kept

log_level: info              # trace | debug | info | warn | error (--log-level overrides)
