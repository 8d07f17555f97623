#!/usr/bin/python3
"""Live registration capture against the real daemon (issue #12): pymodbus
plays the robot. For each pose it writes its flange pose into holding 10..25,
pulses the trigger, waits for the answer and checks input 337 (the recorded
pose index); the daemon, configured with output.registration_capture and a
registration: block, appends the pairs to poses.csv / measurements.jsonl and
serves the sphere in the base frame (input 334..403). Then sphered-register
reads the captured files.

    test_robot_capture.py --sphered PATH --source-dir DIR --register PATH capture
Exit 0 = pass, 1 = fail.
"""
import json
import math
import os
import struct
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "daemon"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from case_runner import check, free_port, run_cases  # noqa: E402
from test_modbus_clients import (CB_TRIGGER, CB_TRIGGER_ENABLE, ST_ACK, ST_BUSY, ST_READY, Plc, bit,  # noqa: E402
                                 daemon_session, sim_scene_config, stop_cleanly, u32)

SPHERE = (10.0, -5.0, 320.0)  # camera frame, mm
# registration: camera -> base = Rz(90) (camera x -> base y), t = (1000, 200, 50)
ROT = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
T = [1000.0, 200.0, 50.0]
POSES = [  # KUKA X Y Z A B C: what the robot controller shows
    (1250.5, -120.25, 880.0, 175.0, -12.5, 178.0),
    (1262.0, -101.5, 875.25, 160.0, 8.0, -170.0),
    (1240.75, -130.0, 890.5, -170.0, 15.0, 172.5),
    (1255.0, -115.0, 870.0, 150.0, -5.0, -175.0),
    (1248.0, -125.5, 884.0, 179.0, 20.0, 165.0),
    (1259.25, -108.0, 879.5, -160.0, -18.0, -168.0),
]


def config(port, capture):
    return sim_scene_config([SPHERE], 12) + f"""modbus:
  enabled: true
  listen: 127.0.0.1
  port: {port}
registration:
  rotation: {ROT}
  translation_mm: {T}
  sigma_rotation_deg: [0.01, 0.01, 0.01]
  sigma_translation_mm: [0.05, 0.05, 0.05]
output:
  registration_capture: {capture}
log_level: info
"""


def f32_regs(v):
    hi, lo = struct.unpack(">HH", struct.pack(">f", v))
    return [hi, lo]


def regs_f32(r, i):
    return struct.unpack(">f", struct.pack(">HH", r[i], r[i + 1]))[0]


def case_capture(a, tmp):
    capture = os.path.join(tmp, "capture")
    port = free_port()
    with daemon_session(a, tmp, config(port, capture)) as d:
        robot = Plc(port, d)
        robot.set_control(CB_TRIGGER_ENABLE)
        base_sigmas = []
        for i, pose in enumerate(POSES, start=1):
            robot.wait(lambda s: bit(s, ST_READY), f"trigger ready before pose {i}")
            regs = [i, 1]  # pose index, convention 1 = kuka
            for v in pose:
                regs += f32_regs(v)
            regs += f32_regs(0.0)  # 7th value unused by kuka
            check(not robot.c.write_registers(10, regs, slave=1).isError(), f"write pose {i}")
            robot.set_control(CB_TRIGGER_ENABLE, CB_TRIGGER)
            robot.wait(lambda s: bit(s, ST_ACK) and not bit(s, ST_BUSY), f"answer to pose {i}")
            r = robot.c.read_input_registers(334, 70, slave=1).registers
            check(r[3] == i, f"pose {i}: input 337 reads {r[3]}, not the recorded index")
            check(r[2] == 1, "input 336: registration configured bit")
            base = [regs_f32(r, 4 + 2 * k) for k in range(4)]
            want = [sum(ROT[row][k] * SPHERE[k] for k in range(3)) + T[row] for row in range(3)]
            check(all(abs(base[k] - want[k]) < 1.0 for k in range(3)), f"base-frame sphere {base[:3]} != {want}")
            base_sigmas.append(base[3])
            seq_v1 = u32(robot.c.read_input_registers(6, 2, slave=1).registers, 0)
            check(u32(r, 0) == seq_v1 and u32(r, 68) == seq_v1, "base block bracketed by the result's seq")
            robot.set_control(CB_TRIGGER_ENABLE)
        robot.c.close()
        stop_cleanly(d)

    # The captured files: the poses as written, paired with their results by frame name.
    lines = [l.strip() for l in open(os.path.join(capture, "poses.csv")) if l.strip() and not l.startswith("#")]
    check(lines[0] == "convention: kuka", f"first line {lines[0]!r}")
    check(lines[1] == "frame,X,Y,Z,A,B,C", f"header {lines[1]!r}")
    rows = [l.split(",") for l in lines[2:]]
    check(len(rows) == len(POSES), f"{len(rows)} poses recorded, {len(POSES)} sent")
    meas = [json.loads(l) for l in open(os.path.join(capture, "measurements.jsonl"))]
    check(len(meas) == len(POSES), f"{len(meas)} measurements recorded")
    for row, m, pose in zip(rows, meas, POSES):
        check(row[0] == m["frame"], f"pose {row[0]} paired with frame {m['frame']}")
        check(all(math.isclose(float(v), p, rel_tol=1e-6, abs_tol=1e-4) for v, p in zip(row[1:], pose)),
              f"recorded {row[1:]} != sent {pose}")
        s = [x for x in m["spheres"] if x["valid"]]
        check(len(s) == 1, f"{m['frame']}: {len(s)} valid spheres")
        check(math.dist([s[0]["position_mm"][k] for k in "xyz"], SPHERE) < 1.0, f"{m['frame']}: position")
        check("position_base_mm" in s[0], f"{m['frame']}: no position_base_mm")
    # The base-frame sigma is finite wherever the sphere's own is (the camera's and the registration's together).
    for m, sb in zip(meas, base_sigmas):
        sm = [x for x in m["spheres"] if x["valid"]][0].get("sigma_mm") or {}
        if all(isinstance(sm.get(k), float) for k in "xyz"):
            own = math.sqrt(sum(sm[k] ** 2 for k in "xyz"))
            check(own <= sb < own + 1.0, f"{m['frame']}: base 3D sigma {sb} vs the sphere's {own}")
        else:
            check(math.isnan(sb), f"{m['frame']}: base sigma {sb} without a sphere sigma")
    # sphered-register reads them; a sphere that never moved is a degenerate set, refused with the reason.
    out = subprocess.run([a.register, "--poses", os.path.join(capture, "poses.csv"), "--measurements",
                          os.path.join(capture, "measurements.jsonl")], capture_output=True, text=True, timeout=60)
    check(out.returncode == 2 and "degenerate poses: the sphere positions lie (nearly) on one line" in out.stderr,
          f"sphered-register on the capture: exit {out.returncode}: {out.stderr}{out.stdout}")


def main():
    return run_cases({"capture": case_capture}, "sphered-capture-", extra_args=("--register",))


if __name__ == "__main__":
    sys.exit(main())
