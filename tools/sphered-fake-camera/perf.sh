#!/bin/sh
# Performance benchmark (not a test): sphered against the fake GigE camera.
#
#   tools/sphered-fake-camera/perf.sh [BUILD_DIR] [SECONDS]
#   PERF_HTTP_CLIENTS=4 tools/sphered-fake-camera/perf.sh [BUILD_DIR] [SECONDS]
#
# Starts sphered-fake-camera on 127.0.0.1 (2592x1944 Mono8, 25 fps, the
# built-in four-sphere scene), runs the daemon against it for SECONDS
# (default 30) with camera.backend aravis, then prints the daemon's figures
# next to the targets: every frame measured with no drops, CPU < 1 core,
# RSS <= 150 MB, latency (frame timestamp -> result available) p99 <= 10 ms.
# CPU and peak RSS are also read from /proc independently of the daemon, and
# the frame rate is counted over the measured window only (SIGUSR1's
# "since start" lines at its two ends), not over the connection at start-up.
#
# With PERF_HTTP_CLIENTS=N the same run measures twice against the same fake
# camera, one phase after the other: first without HTTP (http.enabled false,
# today's configuration), then with the status page on (port PERF_HTTP_PORT,
# default 18080) and N clients each polling what the page loads (/,
# /status.json, /frame.jpg?annotated=1) and /metrics four times a second
# each over a keep-alive connection (poll_http.py beside this script, one
# process); it prints both phases side by side. The targets must hold in both.
# PERF_ROUNDS=R repeats the pair R times (base, http, base, http, ...), so the
# difference can be told from the shared machine's own variation.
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

# The fake camera's default scene is rendered with the paper's calibration.
write_config() {  # http.enabled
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
  enabled: $1
  port: ${HTTP_PORT}
output:
  stats_interval_s: 5
log_level: info
YAML
}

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

CLK=$(getconf CLK_TCK)
status=0

check() {  # name value op limit
  if awk -v v="$2" -v l="$4" -v op="$3" 'BEGIN { exit !((op == "<=" && v <= l) || (op == "<" && v < l) || (op == "==" && v == l)) }'; then
    printf '  PASS  %-38s %s %s %s\n' "$1" "$2" "$3" "$4"
  else
    printf '  FAIL  %-38s %s (target %s %s)\n' "$1" "$2" "$3" "$4"; status=1
  fi
}

# The measured count of the newest "since start" stats line (SIGUSR1).
measured_since_start() {
  grep "stats (SIGUSR1, since start):" "$WORK/daemon.log" | tail -n 1 | tr ' ' '\n' | awk -F= '$1 == "measured" {print $2}'
}
usr1_lines() { grep -c "stats (SIGUSR1, since start):" "$WORK/daemon.log" || true; }
# Sends SIGUSR1 and waits (up to 2 s) for its line; prints the measured count.
mark() {
  n0=$(usr1_lines)
  kill -USR1 "$DAEMON_PID"
  i=0
  while [ "$(usr1_lines)" -le "$n0" ] && [ $i -lt 40 ]; do sleep 0.05; i=$((i + 1)); done
  measured_since_start
}

# The server's own count of answered HTTP requests ("-" without HTTP).
http_requests() {  # clients
  if [ "$1" -gt 0 ]; then
    curl -s --max-time 2 "http://127.0.0.1:$HTTP_PORT/metrics" | awk '$1 == "sphered_http_requests_total" {print $2}'
  else
    echo "-"
  fi
}

# One phase: the daemon started afresh with CLIENTS HTTP pollers; its figures
# go to $WORK/fig.NAME as key=value lines.
run_phase() {  # name clients
  name=$1; clients=$2
  if [ "$clients" -gt 0 ]; then write_config true; else write_config false; fi
  : > "$WORK/daemon.log"
  "$DAEMON" --config "$WORK/perf.yaml" > "$WORK/daemon.log" 2>&1 &
  DAEMON_PID=$!
  POLL_PID=""
  if [ "$clients" -gt 0 ]; then
    # One process, a keep-alive connection per client (as a browser has);
    # it stops by itself just after the measured window.
    /usr/bin/python3 "$(dirname "$0")/poll_http.py" --port "$HTTP_PORT" --clients "$clients" \
      --seconds $((SECONDS_RUN + 4)) > "$WORK/poll.$name.log" 2>&1 &
    POLL_PID=$!
  fi
  # Skip the first seconds (connection, first cold segmentation) in the /proc figures.
  sleep 3
  kill -0 "$DAEMON_PID" 2>/dev/null || { echo "perf.sh: sphered exited:" >&2; cat "$WORK/daemon.log" >&2; exit 2; }
  k0=$(date +%s.%N)
  m0=$(mark)
  t0=$(awk '{print $14 + $15}' "/proc/$DAEMON_PID/stat")
  s0=$(date +%s.%N)
  http0=$(http_requests "$clients")
  sleep "$SECONDS_RUN"
  t1=$(awk '{print $14 + $15}' "/proc/$DAEMON_PID/stat")
  s1=$(date +%s.%N)
  http1=$(http_requests "$clients")
  k1=$(date +%s.%N)
  m1=$(mark)
  hwm_kb=$(awk '/VmHWM/ {print $2}' "/proc/$DAEMON_PID/status")
  rss_kb=$(awk '/VmRSS/ {print $2}' "/proc/$DAEMON_PID/status")
  kill -INT "$DAEMON_PID"
  wait "$DAEMON_PID" || true
  [ -n "$POLL_PID" ] && { wait "$POLL_PID" 2>/dev/null || true; }
  DAEMON_PID=""

  final=$(grep "final stats:" "$WORK/daemon.log" | tail -n 1 || true)
  if [ -z "$final" ]; then
    echo "perf.sh: no 'final stats' line from sphered; its log:" >&2; tail -n 30 "$WORK/daemon.log" >&2; exit 2
  fi
  cp "$WORK/daemon.log" "$WORK/daemon.$name.log"
  {
    echo "$final" | sed 's/.*final stats: //' | tr ' ' '\n'
    awk -v a="$t0" -v b="$t1" -v c="$CLK" -v s0="$s0" -v s1="$s1" 'BEGIN {printf "cpu_proc=%.1f\n", 100 * (b - a) / c / (s1 - s0)}'
    # Both marks are read the same way (signal, then the main loop logs within 50 ms): timed from the signals.
    awk -v a="$m0" -v b="$m1" -v k0="$k0" -v k1="$k1" 'BEGIN {printf "fps_window=%.2f\n", (b - a) / (k1 - k0)}'
    awk -v a="$http0" -v b="$http1" -v s0="$s0" -v s1="$s1" 'BEGIN {if (a == "-") print "http_rps=-"; else printf "http_rps=%.1f\n", (b - a) / (s1 - s0)}'
    echo "rss_proc_mb=$((rss_kb / 1024))"
    echo "hwm_proc_mb=$((hwm_kb / 1024))"
    echo "clients=$clients"
    echo "$final" | sed 's/.*final stats: //' | tr ' ' '\n' | awk -F= '$1 == "received" {r = $2} $1 == "measured" {m = $2} END {print "unmeasured=" r - m}'
  } > "$WORK/fig.$name"
}

fig() { awk -F= -v k="$2" '$1 == k {print $2}' "$WORK/fig.$1"; }

report_phase() {  # name title
  echo "$2"
  echo "  daemon:  $(grep "final stats:" "$WORK/daemon.$1.log" | tail -n 1 | sed 's/.*final stats: //')"
  echo "  window:  $(fig "$1" fps_window) fps measured over the ${SECONDS_RUN} s window; HTTP requests answered $(fig "$1" http_rps)/s"
  echo "  /proc:   cpu $(fig "$1" cpu_proc)% of one core (steady state), rss $(fig "$1" rss_proc_mb) MB, peak rss $(fig "$1" hwm_proc_mb) MB"
  [ -s "$WORK/poll.$1.log" ] && echo "  clients: $(cat "$WORK/poll.$1.log")"
  check "dropped frames" "$(fig "$1" dropped)" "==" 0
  check "incomplete frames" "$(fig "$1" incomplete)" "==" 0
  check "unmeasured frames (received-measured)" "$(( $(fig "$1" received) - $(fig "$1" measured) ))" "<=" 1
  check "cpu % of one core" "$(fig "$1" cpu_proc)" "<" 100
  check "peak rss MB" "$(fig "$1" hwm_proc_mb)" "<=" 150
  check "latency p99 ms" "$(fig "$1" latency_ms_p99)" "<=" 10
}

ROUNDS=${PERF_ROUNDS:-1}
echo "sphered vs fake GigE camera, 2592x1944 Mono8 @ 25 fps on loopback, ${SECONDS_RUN} s measured per phase"
phases=""
r=1
while [ $r -le "$ROUNDS" ]; do
  run_phase "base$r" 0
  report_phase "base$r" "round $r, no HTTP clients (http.enabled false)"
  phases="$phases base$r"
  if [ "$HTTP_CLIENTS" -gt 0 ]; then
    run_phase "http$r" "$HTTP_CLIENTS"
    report_phase "http$r" "round $r, http.enabled and $HTTP_CLIENTS clients each polling /, /status.json, /frame.jpg?annotated=1, /metrics at 4 Hz"
    phases="$phases http$r"
  fi
  r=$((r + 1))
done
if [ "$HTTP_CLIENTS" -gt 0 ] || [ "$ROUNDS" -gt 1 ]; then
  echo
  echo "same run, same machine (base = no HTTP clients, http = $HTTP_CLIENTS clients; load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)):"
  row() {  # title key target
    line=$(printf '  %-32s' "$1")
    for ph in $phases; do line="$line$(printf ' %8s' "$(fig "$ph" "$2")")"; done
    echo "$line   $3"
  }
  line=$(printf '  %-32s' "figure")
  for ph in $phases; do line="$line$(printf ' %8s' "$ph")"; done
  echo "$line   target"
  row "frame rate in the window (fps)" fps_window "25 (the camera's)"
  row "frames unmeasured (recv-meas)" unmeasured "<= 1"
  row "frames dropped" dropped "0"
  row "frames incomplete" incomplete "0"
  row "processing mean (ms)" proc_ms_mean ""
  row "latency p50 (ms)" latency_ms_p50 ""
  row "latency p99 (ms)" latency_ms_p99 "<= 10"
  row "latency max (ms)" latency_ms_max ""
  row "cpu (% of one core, /proc)" cpu_proc "< 100"
  row "peak rss (MB, /proc)" hwm_proc_mb "<= 150"
  row "HTTP requests answered (/s)" http_rps ""
fi
exit $status
