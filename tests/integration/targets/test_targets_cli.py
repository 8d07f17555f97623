#!/usr/bin/python3
"""sphered with a bad `targets:` configuration or bad --teach-target arguments:
exit 2 and a message naming the key (or option), the value and the rule.

    test_targets_cli.py --sphered PATH CASE
"""
import json
import math
import os
import signal
import time
import subprocess
import sys

CONFIG = """calibration:
  camera_matrix: [[2303.0, 0, 1344.9], [0, 2303.6, 1011.0], [0, 0, 1]]
  dist_coeffs: [0, 0, 0, 0, 0]
sphere:
  radius_mm: 8
camera:
  backend: sim
"""

GOOD = "  - name: plate\n    spheres: [[0, 0, 0], [70, 0, 0], [15, 48, 0]]\n"


sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "daemon"))
from case_runner import check, free_port, read_input_registers, run_cases  # noqa: E402


def run(*args):
    return subprocess.run(list(args), capture_output=True, text=True, timeout=30)


def check_config(a, tmp, targets):
    path = os.path.join(tmp, "targets.yaml")
    with open(path, "w") as f:
        f.write(CONFIG + "targets:\n" + targets)
    return run(a.sphered, "--config", path, "--check-config")


def case_too_few_spheres(a, tmp):
    r = check_config(a, tmp, GOOD)
    check(r.returncode == 0, f"a good target: exit {r.returncode}: {r.stderr}")
    r = check_config(a, tmp, "  - name: pair\n    spheres: [[0, 0, 0], [70, 0, 0]]\n")
    check(r.returncode == 2, f"2 spheres: exit {r.returncode} (want 2)")
    for want in ("targets[0].spheres", "[[0, 0, 0], [70, 0, 0]]", "at least 3"):
        check(want in r.stderr, f"2 spheres: stderr does not say {want!r}: {r.stderr!r}")


def case_duplicate_geometries(a, tmp):
    # The same triangle turned by 90 degrees about z: no distance tells them apart.
    r = check_config(a, tmp, GOOD + "  - name: copy\n    spheres: [[0, 0, 5], [0, 70, 5], [-48, 15, 5]]\n")
    check(r.returncode == 2, f"duplicate geometry: exit {r.returncode} (want 2)")
    for want in ("targets[1].spheres", "'plate' and 'copy' are ambiguous", "match_tolerance_mm"):
        check(want in r.stderr, f"duplicate geometry: stderr does not say {want!r}: {r.stderr!r}")
    # A symmetric target (equilateral) is ambiguous with itself.
    r = check_config(a, tmp, "  - name: tri\n    spheres: [[0, 0, 0], [60, 0, 0], [30, 51.9615, 0]]\n")
    check(r.returncode == 2 and "target 'tri' are ambiguous" in r.stderr,
          f"equilateral: exit {r.returncode}: {r.stderr!r}")


def case_teach_arguments(a, tmp):
    r = run(a.sphered, "--teach-target", "plate")
    check(r.returncode == 2 and "--teach-target needs --replay" in r.stderr,
          f"--teach-target alone: exit {r.returncode}: {r.stderr!r}")
    r = run(a.sphered, "--teach-target", "bad name", "--replay", tmp)
    check(r.returncode == 2 and "'bad name'" in r.stderr, f"bad name: exit {r.returncode}: {r.stderr!r}")
    path = os.path.join(tmp, "c.yaml")
    with open(path, "w") as f:
        f.write(CONFIG)
    r = run(a.sphered, "--config", path, "--teach-target", "plate", "--replay", tmp)
    check(r.returncode == 1 and "usable frame" in r.stderr, f"no frames: exit {r.returncode}: {r.stderr!r}")






GEOMETRY = [[0, 0, 0], [83, 0, 0], [20, 62, 0], [50, 25, 40]]


def case_daemon_identifies_target(a, tmp):
    """The live daemon on the simulator: a four-ball target (drawn turned by
    150 degrees about the view axis, so the image-column order is not the
    target's) is identified in every result and published in JSON Lines."""
    c, s = math.cos(math.radians(150)), math.sin(math.radians(150))
    centres = [[c * x - s * y - 0, s * x + c * y + 10, z + 450] for x, y, z in GEOMETRY]
    spheres = ", ".join("{center_mm: [%.4f, %.4f, %.4f]}" % tuple(p) for p in centres)
    out = os.path.join(tmp, "results.jsonl")
    port = free_port()
    # Spheres of ~44 px image radius: without a per-sphere sigma the matching
    # has match_tolerance_mm (0.3 mm) alone, which needs ranges good to ~0.1 mm.
    config = f"""calibration:
  camera_matrix: [[2000, 0, 639.5], [0, 2000, 479.5], [0, 0, 1]]
  image_size: [1280, 960]
sphere:
  radius_mm: 10
camera:
  backend: sim
  fps: 20
  sim:
    supersample: 4
    noise_sigma: 1
    spheres: [{spheres}]
targets:
  - name: plate
    spheres: {GEOMETRY}
output:
  jsonl: {out}
modbus:
  enabled: true
  listen: 127.0.0.1
  port: {port}
"""
    path = os.path.join(tmp, "daemon.yaml")
    with open(path, "w") as f:
        f.write(config)
    p = subprocess.Popen([a.sphered, "--config", path], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 20
        while time.monotonic() < end:
            if os.path.exists(out) and sum(1 for _ in open(out)) >= 8:
                break
            time.sleep(0.1)
        # The target block (input 142..189) of the result the server shows.
        blk = read_input_registers(port, 142, 48)
        status = read_input_registers(port, 2, 1)[0]
        unused = read_input_registers(port, 142 + 48, 48)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
    check(p.returncode == 0, f"exit {p.returncode}: {err}")
    check(blk[0:2] == blk[46:48] and (blk[0] << 16 | blk[1]) > 0, f"target block seq {blk[0:2]} / {blk[46:48]}")
    check(blk[2] & (1 << 4) and blk[2] & (1 << 1) and blk[2] & 1, f"target flags {blk[2]:#06x}: want configured, in view, valid")
    check(blk[3] == 4, f"target block: {blk[3]} spheres matched")
    check(not status & (1 << 14), f"status {status:#06x}: scale alarm set on a correct camera")
    check(unused[2] == 0, f"an unconfigured target block has flags {unused[2]:#06x}")
    lines = [json.loads(l) for l in open(out)]
    check(len(lines) >= 8, f"only {len(lines)} results: {err}")
    for r in lines:
        check(r["status"] == "ok", f"frame {r['seq']}: {r['status']}")
        check(len(r["targets"]) == 1 and r["targets"][0]["name"] == "plate", f"frame {r['seq']}: {r.get('targets')}")
        t = r["targets"][0]
        check(t["spheres_matched"] == 4, f"frame {r['seq']}: {t['spheres_matched']} matched: {t.get('reason')}")
        # The pose (the target origin is where sphere 0 was drawn) and its sigma.
        check(t["valid"], f"frame {r['seq']}: target not valid: {t.get('reason')}")
        o = [t["position_mm"][ax] for ax in "xyz"]
        check(math.dist(o, centres[0]) < 1.0, f"frame {r['seq']}: target origin {o}, drawn at {centres[0]}")
        check(abs(t["euler_zyx_deg"]["rz"] - 150) < 1.0, f"frame {r['seq']}: rz {t['euler_zyx_deg']['rz']} (drawn at 150)")
        check(all(0 < t["sigma"]["position_mm"][ax] < 1 for ax in "xyz"), f"frame {r['seq']}: sigma {t['sigma']}")
        got = {}
        for sp in r["spheres"]:
            check(sp.get("target") == "plate", f"frame {r['seq']}: sphere {sp['id']} not on the target")
            got[sp["target_sphere"]] = sp
        check(sorted(got) == [0, 1, 2, 3], f"frame {r['seq']}: target spheres {sorted(got)}")
        for k, sp in got.items():
            check(sp["id"] == k, f"frame {r['seq']}: target sphere {k} has id {sp['id']}")
            d = math.dist([sp["position_mm"][ax] for ax in "xyz"], centres[k])
            check(d < 2.0, f"frame {r['seq']}: sphere {k} is {d:.2f} mm from where target sphere {k} was drawn")
        for dist in r["distances_mm"]:
            want = math.dist(GEOMETRY[dist["a"]], GEOMETRY[dist["b"]])
            check(abs(dist["d"] - want) < 1.0, f"frame {r['seq']}: distance {dist} vs nominal {want:.3f}")


CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}

if __name__ == "__main__":
    sys.exit(run_cases(CASES, "sphered-tcli-"))
