#!/usr/bin/python3
"""Target poses in the robot base frame and targets on reload, against the
real sphered binary on the simulator (issue #12).

    test_targets_base.py --sphered PATH --source-dir DIR CASE

base_frame_pose: a four-ball target drawn at a known pose (turned and tilted)
with a known `registration:`; every JSON line's base-frame pose
(position_base_mm, quaternion_base, euler_zyx_base_deg, sigma_base) equals
the camera-frame pose of the same line composed with the registration, lies
within K_SIGMA of the simulator's truth transformed by the registration, and
its sigma carries the registration's share (the traces of the rotation and
translation covariances, which no rotation changes); the same over Modbus
(pymodbus): the base-frame target block 404.. bracketed by its sequence,
valid / registered / configured. The simulator's truth is only compared
against, never given to the daemon.

reload_applies_targets: the daemon starts with a target that is not in view
and no registration (no base keys; base block flags: configured only); the
file is changed to the drawn target plus a registration and SIGHUP sent; the
log says what was applied, the new target is identified in the next lines,
with its base-frame pose, and Modbus serves it, without a restart.
Exit 0 = pass, 1 = fail, 77 = skipped (no jsonschema / pymodbus).
"""
import math
import os
import signal
import sys
import time

import numpy as np

try:
    from pymodbus.client import ModbusTcpClient
except ModuleNotFoundError as e:  # Debian 12's pymodbus imports pyserial-asyncio even for TCP
    if e.name != "serial_asyncio":
        raise
    import types
    sys.modules["serial_asyncio"] = types.SimpleNamespace(create_serial_connection=None)
    from pymodbus.client import ModbusTcpClient

# Per-frame bound on |error| / sigma for each of the six pose parameters.
K_SIGMA = 4.0

GEOMETRY = [[0, 0, 0], [83, 0, 0], [20, 62, 0], [50, 25, 40]]
NOT_IN_VIEW = [[0, 0, 0], [120, 0, 0], [0, 35, 0]]  # distances 120, 35, 125: nothing in the scene


def rz(a):
    c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def ry(a):
    c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rx(a):
    c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


# The truth: target -> camera (the target origin is sphere 0).
R_TRUE = rz(150) @ ry(14) @ rx(-11)
T_TRUE = np.array([-5.0, 10.0, 455.0])
CENTRES = [R_TRUE @ np.array(g, float) + T_TRUE for g in GEOMETRY]
# The registration: camera -> base, a camera above the table looking down.
R_REG = rz(-35) @ rx(180)
T_REG = np.array([1250.0, -340.0, 1480.0])
# Isotropic, so the trace check below is exact. Small: the truth is carried
# into the base frame by this exact registration, so only the pose's error is
# seen, and the pose's own uncertainty (here ~0.3 um across, ~2 um along the
# view, ~0.0007 deg) must dominate sigma_base for the k-sigma test to mean
# something; the registration's share of the translation variance (~5 %) is
# still seen by the trace check.
SIG_REG_ROT_DEG = 0.00002
SIG_REG_T_MM = 0.0002


sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "daemon"))
from case_runner import Failure, check, free_port, load_schema, run_cases  # noqa: E402
from test_daemon import Daemon  # noqa: E402
from test_operate import lines_in, wait_until  # noqa: E402


def matrix_yaml(m):
    return "[" + ", ".join("[" + ", ".join("%.15g" % v for v in row) + "]" for row in m) + "]"


def registration_yaml():
    return f"""registration:
  rotation: {matrix_yaml(R_REG)}
  translation_mm: [{T_REG[0]}, {T_REG[1]}, {T_REG[2]}]
  sigma_rotation_deg: [{SIG_REG_ROT_DEG}, {SIG_REG_ROT_DEG}, {SIG_REG_ROT_DEG}]
  sigma_translation_mm: [{SIG_REG_T_MM}, {SIG_REG_T_MM}, {SIG_REG_T_MM}]
"""


def config(out, port, targets, registration):
    spheres = ", ".join("{center_mm: [%.6f, %.6f, %.6f]}" % tuple(p) for p in CENTRES)
    text = f"""calibration:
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
    seed: 11
    spheres: [{spheres}]
targets:
{targets}output:
  jsonl: {out}
modbus:
  enabled: true
  listen: 127.0.0.1
  port: {port}
"""
    return text + (registration_yaml() if registration else "")


def target_yaml(name, geometry):
    # geometry_sigma_mm: 0 because the simulator draws the balls exactly at the
    # nominal geometry (as tests/measure/test_targets_rendered.cpp does).
    return f"  - name: {name}\n    spheres: {geometry}\n    geometry_sigma_mm: 0\n"


def quat_to_matrix(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def log_rotation(R):
    """Rotation vector (rad) of a rotation matrix near the identity."""
    c = max(-1.0, min(1.0, (np.trace(R) - 1) / 2))
    a = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    return v if a < 1e-12 else v * a / math.sin(a)


def xyz(d):
    return np.array([d["x"], d["y"], d["z"]], float)


def pose_of(t, sfx):
    """(R, t, sigma_rotation_deg, sigma_position_mm) of a target's pose in JSON."""
    q = t["quaternion" + sfx]
    R = quat_to_matrix([q["w"], q["x"], q["y"], q["z"]])
    s = t["sigma" + sfx]
    return R, xyz(t["position" + sfx + "_mm"]), xyz(s["rotation_deg"]), xyz(s["position_mm"])


def zyx_deg(R):
    b = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    return np.degrees([math.atan2(R[1, 0], R[0, 0]), b, math.atan2(R[2, 1], R[2, 2])])


def check_base_pose(t, where, stats):
    """One target's base-frame pose in a JSON line against the line's own
    camera pose composed with the registration, and against the truth."""
    check(t["valid"], f"{where}: target not valid: {t.get('reason')}")
    for k in ("position_base_mm", "quaternion_base", "euler_zyx_base_deg", "sigma_base"):
        check(k in t, f"{where}: no {k} with registration: configured: {sorted(t)}")
    Rc, tc, src, stc = pose_of(t, "")
    Rb, tb, srb, stb = pose_of(t, "_base")
    # The composition: base_T_target = base_T_camera * camera_T_target (to the 6-9 decimals of the line).
    check(np.linalg.norm(tb - (R_REG @ tc + T_REG)) < 2e-5, f"{where}: base position {tb} != R tc + t {R_REG @ tc + T_REG}")
    check(np.abs(Rb - R_REG @ Rc).max() < 1e-7, f"{where}: base rotation is not R_reg * R_camera")
    e = t["euler_zyx_base_deg"]
    check(np.abs(np.array([e["rz"], e["ry"], e["rx"]]) - zyx_deg(Rb)).max() < 1e-4,
          f"{where}: euler_zyx_base_deg {e} does not name the quaternion's rotation {zyx_deg(Rb)}")
    # The registration's share of the covariance, from the traces (rotation
    # invariant): rotation tr(C_cam) + 3 s_w^2, translation tr(C_cam) + 3 s_t^2
    # + 2 s_w^2 |t_cam|^2 (the lever arm of the transform's rotation).
    sw = math.radians(SIG_REG_ROT_DEG)
    want_rot = math.sqrt(np.sum(np.radians(src) ** 2) + 3 * sw ** 2)
    got_rot = math.sqrt(np.sum(np.radians(srb) ** 2))
    want_pos = math.sqrt(np.sum(stc ** 2) + 3 * SIG_REG_T_MM ** 2 + 2 * sw ** 2 * (tc @ tc))
    got_pos = math.sqrt(np.sum(stb ** 2))
    check(abs(got_rot / want_rot - 1) < 0.01, f"{where}: base rotation sigma {got_rot:.3g} rad, want {want_rot:.3g}")
    check(abs(got_pos / want_pos - 1) < 0.01, f"{where}: base position sigma {got_pos:.4g} mm, want {want_pos:.4g}")
    # Against the simulator's truth, carried into the base frame by the same registration.
    R_tb, t_tb = R_REG @ R_TRUE, R_REG @ T_TRUE + T_REG
    ew = np.degrees(log_rotation(Rb @ R_tb.T))  # about the base axes, as sigma_base.rotation_deg
    et = tb - t_tb
    z = np.concatenate([ew / srb, et / stb])
    check(np.all(np.isfinite(z)) and np.abs(z).max() < K_SIGMA,
          f"{where}: base pose off the truth by {np.round(z, 2)} sigma (rotation {ew} deg, position {et} mm, "
          f"sigma {srb} deg / {stb} mm)")
    stats.append(z)
    return Rb, tb, srb, stb


def modbus_floats(regs):
    import struct
    return [struct.unpack(">f", struct.pack(">HH", regs[i], regs[i + 1]))[0] for i in range(0, len(regs), 2)]


def read_blocks(port):
    """The camera-frame target block 142.. and the base-frame one 404.. of the
    same result (two FC04 reads, retried until both carry one sequence number)."""
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    end = time.monotonic() + 10
    while not c.connect():
        check(time.monotonic() < end, "pymodbus cannot connect")
        time.sleep(0.1)
    try:
        for _ in range(50):
            cam = c.read_input_registers(142, 48, slave=1)
            base = c.read_input_registers(404, 40, slave=1)
            check(not cam.isError() and not base.isError(), f"Modbus read failed: {cam} / {base}")
            cr, br = cam.registers, base.registers
            seqs = {(cr[0] << 16) | cr[1], (cr[46] << 16) | cr[47], (br[0] << 16) | br[1], (br[38] << 16) | br[39]}
            if len(seqs) == 1:
                return cr, br
            time.sleep(0.02)
        raise Failure("no pair of target block reads with one sequence number in 50 tries")
    finally:
        c.close()


def check_modbus_base(cr, br, where):
    check(cr[2] & 1, f"{where}: camera-frame target block flags {cr[2]:#06x}: not valid")
    check(br[2] == 0b111, f"{where}: base-frame target block flags {br[2]:#06x}, want valid|registered|configured")
    check(br[3] == 0 and br[36] == 0 and br[37] == 0, f"{where}: reserved registers not 0: {br[3]}, {br[36:38]}")
    cf, bf = modbus_floats(cr[6:40]), modbus_floats(br[4:36])
    tc, qc = np.array(cf[0:3]), cf[3:7]
    tb, qb, eb, stb, srb = np.array(bf[0:3]), bf[3:7], bf[7:10], np.array(bf[10:13]), np.array(bf[13:16])
    # float32: ~1e-4 mm at 1500 mm, ~1e-7 in a quaternion
    check(np.linalg.norm(tb - (R_REG @ tc + T_REG)) < 5e-3, f"{where}: Modbus base position {tb} != R tc + t")
    Rb, Rc = quat_to_matrix(qb), quat_to_matrix(qc)
    check(np.abs(Rb - R_REG @ Rc).max() < 2e-6, f"{where}: Modbus base rotation is not R_reg * R_camera")
    check(np.abs(np.array(eb) - zyx_deg(Rb)).max() < 1e-3, f"{where}: Modbus Euler {eb} vs quaternion {zyx_deg(Rb)}")
    R_tb, t_tb = R_REG @ R_TRUE, R_REG @ T_TRUE + T_REG
    z = np.concatenate([np.degrees(log_rotation(Rb @ R_tb.T)) / srb, (tb - t_tb) / stb])
    check(np.all(np.isfinite(z)) and np.abs(z).max() < K_SIGMA, f"{where}: Modbus base pose off the truth by {z} sigma")
    return z


def write(path, text):
    tmp = path + ".new"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)  # the daemon never reads half a file


def case_base_frame_pose(a, tmp):
    v = load_schema(a)
    out, port = os.path.join(tmp, "results.jsonl"), free_port()
    d = Daemon(a.sphered, config(out, port, target_yaml("plate", GEOMETRY), registration=True), tmp)
    try:
        wait_until(lambda: len(lines_in(out)) >= 12, 30, "12 result lines", d)
        cr, br = read_blocks(port)
        rc, _ = d.stop()
        check(rc == 0, f"exit {rc}: {d.stderr()[-2000:]}")
    finally:
        d.kill()
    lines = lines_in(out)
    stats = []
    for r in lines:
        errors = sorted(v.iter_errors(r), key=str)
        check(not errors, f"line {r['seq']} violates docs/jsonl.schema.json: {errors[0].message if errors else ''}")
        check(r["status"] == "ok" and len(r["targets"]) == 1, f"line {r['seq']}: {r['status']} {r.get('targets')}")
        check_base_pose(r["targets"][0], f"line {r['seq']}", stats)
        for sp in r["spheres"]:  # the spheres too, as before
            check("position_base_mm" in sp and sp.get("target") == "plate", f"line {r['seq']}: sphere {sp}")
    zm = check_modbus_base(cr, br, "Modbus")
    z = np.array(stats)
    rms = np.sqrt(np.mean(z ** 2, axis=0))
    print(f"{len(lines)} lines: base-frame pose |error|/sigma max {np.abs(z).max():.2f}, RMS per parameter "
          f"(rot x y z, pos x y z) {np.round(rms, 2)}; Modbus {np.round(np.abs(zm), 2)}")
    t = lines[-1]["targets"][0]
    print(f"last line: sigma {t['sigma']}, sigma_base {t['sigma_base']}")


def case_reload_applies_targets(a, tmp):
    v = load_schema(a)
    out, port = os.path.join(tmp, "results.jsonl"), free_port()
    d = Daemon(a.sphered, config(out, port, target_yaml("bar", NOT_IN_VIEW), registration=False), tmp)
    try:
        wait_until(lambda: len(lines_in(out)) >= 5, 30, "5 result lines", d)
        before = lines_in(out)
        for r in before:
            check([t["name"] for t in r["targets"]] == ["bar"], f"line {r['seq']}: targets {r.get('targets')}")
            t = r["targets"][0]
            check(not t["valid"] and "position_base_mm" not in t, f"line {r['seq']}: 'bar' is not in view: {t}")
            check(all("target" not in sp and "position_base_mm" not in sp for sp in r["spheres"]),
                  f"line {r['seq']}: spheres {r['spheres']}")
        cr, br = read_blocks(port)
        check(br[2] == 0b100, f"before reload: base-frame target block flags {br[2]:#06x}, want configured only")
        check(all(math.isnan(x) for x in modbus_floats(br[4:36])), "before reload: base-frame block not NaN")
        n_before = len(before)
        pid = d.proc.pid
        write(d.config, config(out, port, target_yaml("plate", GEOMETRY), registration=True))
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: "reload: targets now plate" in d.stderr(), 15, "the reload's log line", d)
        log = d.stderr()
        applied = [l for l in log.splitlines() if "reload: applied" in l]
        check(applied and "targets" in applied[-1] and "registration" in applied[-1],
              f"reload log does not name targets and registration as applied: {applied}")
        check("needs a restart" not in log, f"a targets/registration change asked for a restart:\n{log[-2000:]}")
        check("reload: registration applied" in log, f"no registration line in the log:\n{log[-2000:]}")

        def plate_lines():
            return [r for r in lines_in(out)[n_before:] if r["targets"] and r["targets"][0]["name"] == "plate"]

        wait_until(lambda: len(plate_lines()) >= 6, 30, "6 lines with the new target", d)
        cr, br = read_blocks(port)
        check(d.proc.poll() is None and d.proc.pid == pid, "the daemon restarted")
        rc, _ = d.stop()
        check(rc == 0, f"exit {rc}: {d.stderr()[-2000:]}")
    finally:
        d.kill()
    after = lines_in(out)[n_before:]
    # Frames measured before the switch may still name 'bar'; from the first
    # 'plate' line on, every line has the new target, identified, in both frames.
    first = next(i for i, r in enumerate(after) if r["targets"][0]["name"] == "plate")
    stats = []
    for r in after[first:]:
        errors = sorted(v.iter_errors(r), key=str)
        check(not errors, f"line {r['seq']} violates docs/jsonl.schema.json: {errors[0].message if errors else ''}")
        check([t["name"] for t in r["targets"]] == ["plate"], f"line {r['seq']}: targets {r['targets']}")
        t = r["targets"][0]
        check(t["spheres_matched"] == 4, f"line {r['seq']}: {t['spheres_matched']} matched: {t.get('reason')}")
        got = sorted((sp["target_sphere"], sp["id"]) for sp in r["spheres"] if sp.get("target") == "plate")
        check(got == [(0, 0), (1, 1), (2, 2), (3, 3)], f"line {r['seq']}: target spheres / ids {got}")
        check_base_pose(t, f"line {r['seq']}", stats)
    check_modbus_base(cr, br, "Modbus after reload")
    check(len(after) - first >= 6, f"only {len(after) - first} lines after the reload")
    print(f"{n_before} lines before, {first} in between, {len(after) - first} after the reload with 'plate' "
          f"identified; base-frame |error|/sigma max {np.abs(np.array(stats)).max():.2f}")


CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}

if __name__ == "__main__":
    sys.exit(run_cases(CASES, "sphered-tbase-"))
