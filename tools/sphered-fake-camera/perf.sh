#!/bin/sh
# Performance benchmark (not a test): sphered against the fake GigE camera.
#
#   tools/sphered-fake-camera/perf.sh [BUILD_DIR] [SECONDS]
#   PERF_HTTP_CLIENTS=4 tools/sphered-fake-camera/perf.sh ...
#
# With PERF_HTTP_CLIENTS=N the status page is on (http.enabled, port
# PERF_HTTP_PORT, default 18080) and N curl clients poll what the page loads
# (/status.json, /frame.jpg?annotated=1) and /metrics four times a second each
# while the daemon is measured: the targets below must hold all the same.
#
# Starts sphered-fake-camera on 127.0.0.1 (2592x1944 Mono8, 25 fps, the
# built-in four-sphere scene), runs the daemon against it for SECONDS
# (default 30) with camera.backend aravis, then prints the daemon's final
# figures next to the targets: every frame measured with no drops, CPU < 1
# core, RSS <= 150 MB, latency (frame timestamp -> result available) p99 <= 10 ms.
# CPU and peak RSS are also read from /proc independently of the daemon.
# Exit status 0 when every target is met, 1 when one is missed, 2 on set-up errors.
set -eu

BUILD=${1:-build}
SECONDS_RUN=${2:-30}
FAKE="$BUILD/tools/sphered-fake-camera/sphered-fake-camera"
DAEMON="$BUILD/src/sphered"
for bin in "$FAKE" "$DAEMON"; do
  [ -x "$bin" ] || { echo "perf.sh: $bin not built (cmake --build $BUILD --target sphered sphered-fake-camera)" >&2; exit 2; }
done

WORK=$(mktemp -d)
FAKE_PID=""
DAEMON_PID=""
cleanup() {
  [ -n "$DAEMON_PID" ] && kill "$DAEMON_PID" 2>/dev/null || true
  [ -n "$FAKE_PID" ] && kill "$FAKE_PID" 2>/dev/null || true
  wait 2>/dev/null || true
  rm -rf "$WORK"
}
trap cleanup EXIT INT TERM

HTTP_CLIENTS=${PERF_HTTP_CLIENTS:-0}
HTTP_PORT=${PERF_HTTP_PORT:-18080}
HTTP_ENABLED=false
[ "$HTTP_CLIENTS" -gt 0 ] && HTTP_ENABLED=true

# The fake camera's default scene is rendered with the paper's calibration.
cat > "$WORK/perf.yaml" <<YAML
calibration:
  camera_matrix: [[2303.012, 0, 1344.870], [0, 2303.633, 1010.973], [0, 0, 1]]
  dist_coeffs: [-0.123, 0.132, -0.000382, -0.000755, 0.027]
  image_size: [2592, 1944]
sphere:
  radius_mm: 14.0
camera:
  backend: aravis
  device: "127.0.0.1"
  frame_rate_hz: 25
  exposure_us: 10000
  buffer_count: 8
  gige:
    # Jumbo-sized packets, as a 2592x1944 GigE camera would be set up; the
    # fake camera cannot negotiate (no test packet), so it is set explicitly.
    packet_size: 8972
modbus:
  enabled: false
http:
  enabled: ${HTTP_ENABLED}
  port: ${HTTP_PORT}
output:
  stats_interval_s: 5
log_level: info
YAML

"$FAKE" --address 127.0.0.1 --fps 25 --stats-interval 0 > "$WORK/fake.log" 2>&1 &
FAKE_PID=$!
# Rendering the scene takes a moment; wait until it serves.
i=0
until grep -q "serving GigE Vision" "$WORK/fake.log"; do
  i=$((i + 1))
  if [ $i -gt 300 ] || ! kill -0 "$FAKE_PID" 2>/dev/null; then
    echo "perf.sh: the fake camera did not start:" >&2; cat "$WORK/fake.log" >&2; exit 2
  fi
  sleep 0.1
done

"$DAEMON" --config "$WORK/perf.yaml" > "$WORK/daemon.log" 2>&1 &
DAEMON_PID=$!
CLK=$(getconf CLK_TCK)
POLL_PIDS=""
if [ "$HTTP_CLIENTS" -gt 0 ]; then
  # Each client stops by itself after the run (bounded in time and count).
  polls=$(( (SECONDS_RUN + 5) * 4 ))
  c=0
  while [ $c -lt "$HTTP_CLIENTS" ]; do
    ( n=0; while [ $n -lt $polls ] && kill -0 "$DAEMON_PID" 2>/dev/null; do
        curl -s -o /dev/null --max-time 2 "http://127.0.0.1:$HTTP_PORT/status.json" \
             -o /dev/null "http://127.0.0.1:$HTTP_PORT/frame.jpg?annotated=1" \
             -o /dev/null "http://127.0.0.1:$HTTP_PORT/metrics" || true
        n=$((n + 1)); sleep 0.25
      done ) &
    POLL_PIDS="$POLL_PIDS $!"
    c=$((c + 1))
  done
fi
# Skip the first seconds (connection, first cold segmentation) in the /proc figures.
sleep 3
kill -0 "$DAEMON_PID" 2>/dev/null || { echo "perf.sh: sphered exited:" >&2; cat "$WORK/daemon.log" >&2; exit 2; }
t0=$(awk '{print $14 + $15}' "/proc/$DAEMON_PID/stat")
s0=$(date +%s.%N)
sleep "$SECONDS_RUN"
t1=$(awk '{print $14 + $15}' "/proc/$DAEMON_PID/stat")
s1=$(date +%s.%N)
hwm_kb=$(awk '/VmHWM/ {print $2}' "/proc/$DAEMON_PID/status")
rss_kb=$(awk '/VmRSS/ {print $2}' "/proc/$DAEMON_PID/status")
http_served=""
if [ "$HTTP_CLIENTS" -gt 0 ]; then
  http_served=$(curl -s --max-time 2 "http://127.0.0.1:$HTTP_PORT/metrics" | awk '/^sphered_http_(requests|frames_encoded)_total/ {printf "%s=%s ", $1, $2}')
fi
kill -INT "$DAEMON_PID"
wait "$DAEMON_PID" || true
for p in $POLL_PIDS; do wait "$p" 2>/dev/null || true; done
DAEMON_PID=""

final=$(grep "final stats:" "$WORK/daemon.log" | tail -n 1 || true)
if [ -z "$final" ]; then
  echo "perf.sh: no 'final stats' line from sphered; its log:" >&2; tail -n 30 "$WORK/daemon.log" >&2; exit 2
fi
field() { echo "$final" | tr ' ' '\n' | awk -F= -v k="$1" '$1 == k {print $2}'; }

cpu_proc=$(awk -v a="$t0" -v b="$t1" -v c="$CLK" -v s0="$s0" -v s1="$s1" 'BEGIN {printf "%.1f", 100 * (b - a) / c / (s1 - s0)}')
echo "sphered vs fake GigE camera, 2592x1944 Mono8 @ 25 fps on loopback, ${SECONDS_RUN} s measured"
echo "  daemon:  $final" | sed 's/.*final stats: /  daemon:  /'
[ "$HTTP_CLIENTS" -gt 0 ] && echo "  http:    $HTTP_CLIENTS clients polling /status.json, /frame.jpg?annotated=1, /metrics at 4 Hz: $http_served"
echo "  /proc:   cpu ${cpu_proc}% of one core (steady state), rss $((rss_kb / 1024)) MB, peak rss $((hwm_kb / 1024)) MB"

received=$(field received); measured=$(field measured); dropped=$(field dropped)
incomplete=$(field incomplete); p99=$(field latency_ms_p99)
status=0
check() {  # name value op limit
  if awk -v v="$2" -v l="$4" -v op="$3" 'BEGIN { exit !((op == "<=" && v <= l) || (op == "<" && v < l) || (op == "==" && v == l)) }'; then
    printf '  PASS  %-34s %s %s %s\n' "$1" "$2" "$3" "$4"
  else
    printf '  FAIL  %-34s %s (target %s %s)\n' "$1" "$2" "$3" "$4"; status=1
  fi
}
check "dropped frames" "$dropped" "==" 0
check "incomplete frames" "$incomplete" "==" 0
check "unmeasured frames (received-measured)" "$((received - measured))" "<=" 1
check "cpu % of one core" "$cpu_proc" "<" 100
check "peak rss MB" "$((hwm_kb / 1024))" "<=" 150
check "latency p99 ms" "$p99" "<=" 10
exit $status
