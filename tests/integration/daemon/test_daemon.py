#!/usr/bin/python3
"""Black-box tests of the sphered binary.

Each case starts the real daemon (sim or folder backend) as a child process,
optionally with a test NOTIFY_SOCKET (an AF_UNIX datagram socket, as systemd
provides), and checks what it says and how it exits.

    test_daemon.py --sphered PATH --source-dir DIR CASE
Exit 0 = pass, 1 = fail, 77 = skipped.
"""
import json
import os
import signal
import socket
import subprocess
import sys
import time

from case_runner import Failure, check, free_port, read_input_registers, run_cases

CALIBRATION = """
calibration:
  camera_matrix: [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]]
  image_size: [320, 240]
sphere:
  radius_mm: 10
"""


def sim_config(extra_sim="", fps=20, output=""):
    return CALIBRATION + f"""
camera:
  backend: sim
  fps: {fps}
  frame_timeout_ms: 500
  sim:
    supersample: 4
    noise_sigma: 1
    spheres: [{{center_mm: [5, -3, 250]}}]
{extra_sim}
output:
  stats_interval_s: 1
{output}
"""




class NotifySocket:
    """Receives sd_notify datagrams; keeps (monotonic time, {key: value}) per message."""

    def __init__(self, path):
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.messages = []

    def pump(self, seconds):
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.sock.settimeout(left)
            try:
                data = self.sock.recv(4096)
            except socket.timeout:
                return
            fields = {}
            for line in data.decode().splitlines():
                k, _, v = line.partition("=")
                fields[k] = v
            self.messages.append((time.monotonic(), fields))

    def wait_for(self, key, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if any(key in m for _, m in self.messages):
                return True
            self.pump(min(0.1, max(0.0, end - time.monotonic())))
        return any(key in m for _, m in self.messages)

    def times(self, key):
        return [t for t, m in self.messages if key in m]

    def values(self, key):
        return [m[key] for _, m in self.messages if key in m]

    def close(self):
        self.sock.close()


class Daemon:
    def __init__(self, sphered, config_text, workdir, notify=None, watchdog_usec=None, args=()):
        self.config = os.path.join(workdir, "sphered.yaml")
        with open(self.config, "w") as f:
            f.write(config_text)
        env = dict(os.environ)
        env.pop("NOTIFY_SOCKET", None)
        env.pop("WATCHDOG_USEC", None)
        env.pop("WATCHDOG_PID", None)
        if notify:
            env["NOTIFY_SOCKET"] = notify.path
        if watchdog_usec:
            env["WATCHDOG_USEC"] = str(watchdog_usec)
        self.stderr_path = os.path.join(workdir, "stderr.log")
        self.stdout_path = os.path.join(workdir, "stdout.log")
        self.err = open(self.stderr_path, "w")
        self.out = open(self.stdout_path, "w")
        self.proc = subprocess.Popen([sphered, "--config", self.config, *args], env=env,
                                     stdout=self.out, stderr=self.err)

    def stop(self, sig=signal.SIGTERM, limit=1.0):
        """Sends `sig`; returns (exit code, seconds until exit)."""
        t0 = time.monotonic()
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise Failure("sphered did not exit within 10 s of the signal")
        return rc, time.monotonic() - t0

    def stderr(self):
        self.err.flush()
        with open(self.stderr_path) as f:
            return f.read()

    def stdout(self):
        self.out.flush()
        with open(self.stdout_path) as f:
            return f.read()

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.err.close()
        self.out.close()

    def tail(self, lines=20):
        """The end of stderr: enough to say why a case failed without burying the failure."""
        return "".join(self.stderr().splitlines(keepends=True)[-lines:])


def run(sphered, *args, timeout=20):
    return subprocess.run([sphered, *args], capture_output=True, text=True, timeout=timeout)


# --- cases --------------------------------------------------------------------

def case_version(a, tmp):
    r = run(a.sphered, "--version")
    check(r.returncode == 0, f"--version exit {r.returncode}")
    check(r.stdout.startswith("sphered ") and any(c.isdigit() for c in r.stdout), f"--version printed {r.stdout!r}")


def case_bad_arguments(a, tmp):
    r = run(a.sphered, "--bogus")
    check(r.returncode == 2, f"unknown argument: exit {r.returncode}")
    check("--bogus" in r.stderr, f"stderr does not name the argument: {r.stderr!r}")
    r = run(a.sphered, "--config")
    check(r.returncode == 2 and "needs a value" in r.stderr, f"missing value: {r.returncode} {r.stderr!r}")


def case_check_config_shipped(a, tmp):
    # The simulator demo carries its own calibration and is valid as shipped.
    path = os.path.join(a.source_dir, "config", "sphered-sim.yaml")
    r = run(a.sphered, "--config", path, "--check-config")
    check(r.returncode == 0, f"sphered-sim.yaml: --check-config exit {r.returncode}: {r.stderr}")
    check("configuration valid" in r.stdout, f"sphered-sim.yaml: stdout {r.stdout!r}")
    # The real-camera config must not pass until this camera is calibrated, and
    # the message says how (a copy, as installed in /etc/sphered/, without calibration.yaml).
    etc = os.path.join(tmp, "etc-sphered")
    os.makedirs(etc)
    real = os.path.join(etc, "sphered.yaml")
    with open(os.path.join(a.source_dir, "config", "sphered.yaml")) as f, open(real, "w") as g:
        g.write(f.read())
    r = run(a.sphered, "--config", real, "--check-config")
    cal = os.path.join(etc, "calibration.yaml")
    check(r.returncode == 2, f"sphered.yaml without a calibration: exit {r.returncode} (want 2): {r.stderr}")
    for want in ("calibration_file", "sphered-calibrate --images DIR", "--output " + cal):
        check(want in r.stderr, f"sphered.yaml without a calibration: stderr lacks {want!r}: {r.stderr!r}")
    # With the camera's calibration beside it (here the simulator's camera, in
    # sphered-calibrate's layout) the rest of the shipped file is valid.
    with open(cal, "w") as f:
        f.write("calibration:\n  camera_matrix: [[2303.012, 0, 1344.870], [0, 2303.633, 1010.973], [0, 0, 1]]\n"
                "  dist_coeffs: [-0.123, 0.132, -0.000382, -0.000755, 0.027]\n  image_size: [2592, 1944]\n"
                "metadata:\n  tool: test\n")
    r = run(a.sphered, "--config", real, "--check-config")
    if "built without the Aravis backend" in r.stderr:
        return  # a build without Aravis cannot validate camera.backend: aravis
    check(r.returncode == 0, f"sphered.yaml with a calibration: --check-config exit {r.returncode}: {r.stderr}")
    check("configuration valid (camera.backend aravis)" in r.stdout, f"sphered.yaml: stdout {r.stdout!r}")


def case_check_config_bad(a, tmp):
    path = os.path.join(tmp, "bad.yaml")
    with open(path, "w") as f:
        f.write(sim_config().replace("fps: 20", "fps: -5"))
    r = run(a.sphered, "--config", path, "--check-config")
    check(r.returncode == 2, f"bad value: exit {r.returncode}")
    check("camera.fps" in r.stderr and "-5" in r.stderr, f"stderr does not name key and value: {r.stderr!r}")
    with open(path, "w") as f:
        f.write(sim_config(extra_sim="    spherez: []"))
    r = run(a.sphered, "--config", path, "--check-config")
    check(r.returncode == 2 and "camera.sim.spherez" in r.stderr, f"unknown key: {r.returncode} {r.stderr!r}")
    r = run(a.sphered, "--config", os.path.join(tmp, "missing.yaml"), "--check-config")
    check(r.returncode == 2 and "--config" in r.stderr, f"missing file: {r.returncode} {r.stderr!r}")


def case_startup_failure(a, tmp):
    path = os.path.join(tmp, "folder.yaml")
    with open(path, "w") as f:
        f.write(CALIBRATION + "camera:\n  backend: folder\n  folder: {path: /nonexistent/sphered-frames}\n")
    r = run(a.sphered, "--config", path)
    check(r.returncode == 1, f"missing folder: exit {r.returncode} (want 1)")
    check("/nonexistent/sphered-frames" in r.stderr, f"stderr does not name the folder: {r.stderr!r}")


def clean_exit(a, tmp, sig):
    notify = NotifySocket(os.path.join(tmp, "notify.sock"))
    d = Daemon(a.sphered, sim_config(), tmp, notify=notify, watchdog_usec=500_000)
    try:
        check(notify.wait_for("READY", 15), "no READY=1 within 15 s; stderr:\n" + d.stderr())
        ready_at = notify.times("READY")[0]
        notify.pump(1.5)
        pings = [t for t in notify.times("WATCHDOG") if t >= ready_at]
        check(len(pings) >= 3, f"{len(pings)} WATCHDOG=1 in 1.5 s with WATCHDOG_USEC=0.5 s")
        check(all(v == "1" for v in notify.values("WATCHDOG")), "WATCHDOG value is not 1")
        statuses = notify.values("STATUS")
        check(any("fps" in s for s in statuses), f"no STATUS with fps: {statuses}")
        rc, took = d.stop(sig)
        notify.pump(0.2)
        check(rc == 0, f"exit code {rc} after {sig.name}; stderr:\n" + d.stderr())
        check(took <= 1.0, f"took {took:.2f} s to exit after {sig.name}")
        check(notify.wait_for("STOPPING", 0.5), "no STOPPING=1")
        err = d.stderr()
        check(f"stopping ({sig.name})" in err, "no 'stopping' log line")
        final = [l for l in err.splitlines() if "final stats:" in l]
        check(len(final) == 1, "no final stats line")
        for key in ("fps=", "received=", "measured=", "dropped=", "cpu_pct=", "rss_mb=", "latency_ms_p50=",
                    "latency_ms_p99="):
            check(key in final[0], f"final stats lacks {key}: {final[0]}")
        check(any("stats: fps=" in l and "final" not in l for l in err.splitlines()), "no periodic stats line")
    finally:
        d.kill()
        notify.close()


def case_sigterm_clean_exit(a, tmp):
    clean_exit(a, tmp, signal.SIGTERM)


def case_sigint_clean_exit(a, tmp):
    clean_exit(a, tmp, signal.SIGINT)


def case_watchdog_stops_when_frames_stop(a, tmp):
    frames = os.path.join(tmp, "frames")
    os.mkdir(frames)
    # 8 plain 320x240 PGM frames, played once at 10 fps: ~0.8 s of frames, then none.
    for i in range(8):
        with open(os.path.join(frames, f"f{i:02d}.pgm"), "wb") as f:
            f.write(b"P5\n320 240\n255\n" + bytes([20 + i]) * (320 * 240))
    config = CALIBRATION + f"""
camera:
  backend: folder
  fps: 10
  frame_timeout_ms: 300
  reopen_after_ms: 600000
  folder: {{path: {frames}, loop: false}}
output:
  stats_interval_s: 0
"""
    notify = NotifySocket(os.path.join(tmp, "notify.sock"))
    d = Daemon(a.sphered, config, tmp, notify=notify, watchdog_usec=400_000)
    try:
        check(notify.wait_for("READY", 15), "no READY=1; stderr:\n" + d.stderr())
        ready_at = notify.times("READY")[0]
        notify.pump(4.5)
        pings = [t - ready_at for t in notify.times("WATCHDOG") if t >= ready_at]
        check(len(pings) >= 2, f"only {len(pings)} pings while frames flowed")
        check(max(pings) < 2.0, f"WATCHDOG=1 still sent {max(pings):.2f} s after READY, frames stopped at ~0.8 s")
        check(d.proc.poll() is None, "sphered exited on its own")
        statuses = notify.values("STATUS")
        check(any("frame_timeout" in s for s in statuses), f"STATUS never reported frame_timeout: {statuses}")
        err = d.stderr()
        check("withholding WATCHDOG=1" in err, "no log line about withholding the watchdog")
        check("no frame for" in err, "the stall was not logged")
        rc, took = d.stop()
        check(rc == 0 and took <= 1.0, f"exit {rc} after {took:.2f} s")
    finally:
        d.kill()
        notify.close()


def case_sim_measures_truth(a, tmp):
    truth_path = os.path.join(tmp, "truth.jsonl")
    out_path = os.path.join(tmp, "results.jsonl")
    config = sim_config(
        extra_sim=f"    motion: {{kind: linear, velocity_mm_s: [20, 0, 0], travel_mm: 10}}\n"
                  f"    truth_jsonl: {truth_path}",
        output=f"  jsonl: {out_path}")
    d = Daemon(a.sphered, config, tmp)
    try:
        end = time.monotonic() + 20
        while time.monotonic() < end:
            if os.path.exists(out_path) and sum(1 for _ in open(out_path)) >= 15:
                break
            time.sleep(0.1)
        rc, _ = d.stop()
        check(rc == 0, f"exit {rc}")
    finally:
        d.kill()
    truth = {}
    for line in open(truth_path):
        t = json.loads(line)
        truth[t["seq"]] = t["spheres"]
    results = [json.loads(l) for l in open(out_path)]
    check(len(results) >= 15, f"only {len(results)} results")
    xs = []
    for r in results:
        # "seq" numbers the lines of the file; "frame_seq" is the frame's own
        # sequence, the key of the truth (a frame dropped under load makes the two differ).
        f = r["frame_seq"]
        check(f in truth, f"result for frame {f} has no truth")
        check(r["status"] == "ok", f"frame {f}: status {r['status']} {r.get('error', '')}")
        s = r["spheres"][0]
        check(s["valid"], f"frame {f}: sphere invalid: {s.get('reason')}")
        p = s["position_mm"]
        c = truth[f][0]["center_mm"]
        err = sum((p[k] - c[i]) ** 2 for i, k in enumerate("xyz")) ** 0.5
        check(err < 1.0, f"frame {f} (line seq {r['seq']}): measured {p}, truth {c}, error {err:.3f} mm")
        xs.append(c[0])
    check(max(xs) - min(xs) > 2.0, "the sphere did not move between results")






def case_modbus_serves_results(a, tmp):
    port = free_port()
    config = sim_config() + f"modbus:\n  enabled: true\n  listen: 127.0.0.1\n  port: {port}\n"
    notify = NotifySocket(os.path.join(tmp, "notify.sock"))
    d = Daemon(a.sphered, config, tmp, notify=notify)
    try:
        check(notify.wait_for("READY", 15), "no READY=1; stderr:\n" + d.stderr())
        r1 = read_input_registers(port, 0, 10)
        time.sleep(0.5)
        r2 = read_input_registers(port, 0, 10)
        check(r1[0] == 0x5350, f"magic register {r1[0]:#x}")
        counter = lambda r: (r[8] << 16) | r[9]
        check(counter(r2) > counter(r1) > 0, f"frame counter did not advance: {counter(r1)} -> {counter(r2)}")
        rc, took = d.stop()
        check(rc == 0 and took <= 1.0, f"exit {rc} after {took:.2f} s")
    finally:
        d.kill()
        notify.close()
    # The port is taken: a second daemon cannot start (start-up failure, exit 1).
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as blocker:
        blocker.bind(("127.0.0.1", port))
        blocker.listen(1)
        path = os.path.join(tmp, "clash.yaml")
        with open(path, "w") as f:
            f.write(config)
        r = run(a.sphered, "--config", path)
        check(r.returncode == 1, f"port clash: exit {r.returncode} (want 1): {r.stderr}")


CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}


def main():
    return run_cases(CASES, "sphered-it-")


if __name__ == "__main__":
    sys.exit(main())
