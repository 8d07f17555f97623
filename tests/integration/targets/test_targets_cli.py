#!/usr/bin/python3
"""sphered with a bad `targets:` configuration or bad --teach-target arguments:
exit 2 and a message naming the key (or option), the value and the rule.

    test_targets_cli.py --sphered PATH CASE
"""
import argparse
import os
import subprocess
import sys
import tempfile

CONFIG = """calibration:
  camera_matrix: [[2303.0, 0, 1344.9], [0, 2303.6, 1011.0], [0, 0, 1]]
  dist_coeffs: [0, 0, 0, 0, 0]
sphere:
  radius_mm: 8
camera:
  backend: sim
"""

GOOD = "  - name: plate\n    spheres: [[0, 0, 0], [70, 0, 0], [15, 48, 0]]\n"


class Failure(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise Failure(msg)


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


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--sphered", required=True)
    p.add_argument("case")
    a = p.parse_args()
    fn = globals().get("case_" + a.case)
    if not fn:
        print(f"unknown case {a.case}")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        try:
            fn(a, tmp)
        except Failure as e:
            print(f"FAIL: {e}")
            return 1
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
