#!/usr/bin/python3
"""The real sphered daemon (sim backend, static scene of 3 spheres) read over
Modbus TCP by independent clients: pymodbus 3.0 (Debian), mbpoll (Debian) and
a libmodbus program (modbus_read_block).

    test_modbus_clients.py --sphered PATH --source-dir DIR --libmodbus-client PATH CASE
CASE: ABCD | CDAB  (positions and distances through FC04 and the FC03 mirror in
      that float word order, trigger/ack handshake, buffered mode)
      hostile      (smuggled-write frame refused, silent client does not delay)
Exit 0 = pass, 1 = fail, 77 = skipped (a client tool is not installed).
"""
import contextlib
import math
import os
import shutil
import socket
import struct
import subprocess
import sys
import time

try:
    from pymodbus.client import ModbusTcpClient
except ModuleNotFoundError as e:  # Debian 12's pymodbus imports pyserial-asyncio even for TCP
    if e.name != "serial_asyncio":
        raise
    import types
    sys.modules["serial_asyncio"] = types.SimpleNamespace(create_serial_connection=None)
    from pymodbus.client import ModbusTcpClient
from pymodbus.constants import Endian
from pymodbus.other_message import ReportSlaveIdRequest
from pymodbus.payload import BinaryPayloadDecoder

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "daemon"))
from case_runner import Failure, check, free_port, run_cases  # noqa: E402
from test_daemon import Daemon  # noqa: E402

# The scene: sphere centres in mm (camera frame), radius 12 mm.
SCENE = [(-45.0, -12.0, 320.0), (0.0, 18.0, 335.0), (50.0, -6.0, 310.0)]
RADIUS_MM = 12.0
# Accuracy bound for this scene (640x480, f = 800 px, blur 0.8 px, noise 2):
# 3D position error and distance error, mm.
POS_TOL_MM = 1.0
DIST_TOL_MM = 1.0

MAGIC, BLOCK, MIRROR = 0x5350, 122, 1000
ST_RESULT_VALID, ST_BUSY, ST_READY, ST_ACK, ST_DONE, ST_OVERRUN = 3, 4, 5, 6, 8, 10
CB_TRIGGER_ENABLE, CB_TRIGGER, CB_ACK, CB_BUFFER = 0, 1, 2, 5


def sim_scene_config(centres, radius_mm, sphere_extra="", camera_extra=""):
    """The calibration and sim camera both Modbus scripts' daemons run (640x480,
    f = 800 px, 25 fps, a bright look with blur 0.8 px and noise 2, seed 7) with
    spheres at `centres` (mm, camera frame): one scene, so the tolerances
    above hold for both. The extras are lines for the sphere: and camera:
    sections."""
    spheres = "\n".join(f"      - center_mm: [{x}, {y}, {z}]" for x, y, z in centres)
    return f"""
calibration:
  camera_matrix: [[800, 0, 319.5], [0, 800, 239.5], [0, 0, 1]]
  image_size: [640, 480]
sphere:
  radius_mm: {radius_mm}
{sphere_extra}camera:
  backend: sim
  fps: 25
{camera_extra}  sim:
    look: bright
    background: 20
    foreground: 200
    blur_sigma_px: 0.8
    noise_sigma: 2.0
    seed: 7
    supersample: 8
    spheres:
{spheres}
"""


def config(port, word_order):
    return sim_scene_config(SCENE, RADIUS_MM, sphere_extra="  expected_count: 3\n",
                            camera_extra="  frame_timeout_ms: 2000\n") + f"""    motion: {{kind: static}}
modbus:
  enabled: true
  listen: 127.0.0.1
  port: {port}
  float_word_order: {word_order}
  result_queue_depth: 8
output:
  stats_interval_s: 5
log_level: info
"""


def u32(r, i):
    return (r[i] << 16) | r[i + 1]


def decode_floats(regs, word_order):
    """pymodbus decoding; Modbus floats are big-endian inside each register."""
    d = BinaryPayloadDecoder.fromRegisters(
        regs, byteorder=Endian.Big, wordorder=Endian.Big if word_order == "ABCD" else Endian.Little)
    return [d.decode_32bit_float() for _ in range(len(regs) // 2)]


def expected_distances():
    return [math.dist(SCENE[i], SCENE[i + 1]) for i in range(len(SCENE) - 1)]


def check_block(regs, word_order, who):
    """Positions and distances of one full block against the scene."""
    check(len(regs) == BLOCK, f"{who}: {len(regs)} registers")
    check(regs[0] == MAGIC and regs[1] == 1, f"{who}: magic/version {regs[0]:#x}/{regs[1]}")
    check(u32(regs, 6) == u32(regs, 120), f"{who}: seq begin {u32(regs, 6)} != seq end {u32(regs, 120)}")
    check(regs[19] == (0 if word_order == "ABCD" else 1), f"{who}: word order register {regs[19]}")
    check(regs[16] == 3 and regs[18] & 7 == 7, f"{who}: N={regs[16]} valid bits={regs[18]:#x}")
    spheres = decode_floats(regs[20:84], word_order)
    for i, truth in enumerate(SCENE):
        pos = spheres[4 * i:4 * i + 3]
        err = math.dist(pos, truth)
        check(err < POS_TOL_MM, f"{who}: sphere {i} at {pos}, scene {truth}, error {err:.3f} mm")
    for i in range(3, 8):
        check(all(math.isnan(v) for v in spheres[4 * i:4 * i + 4]), f"{who}: unused sphere slot {i} not NaN")
    dists = decode_floats(regs[84:100], word_order)
    for j, d in enumerate(expected_distances()):
        check(abs(dists[j] - d) < DIST_TOL_MM, f"{who}: distance {j} = {dists[j]:.3f}, scene {d:.3f}")
    check(all(math.isnan(v) for v in dists[2:]), f"{who}: unused distance slots not NaN")
    check(regs[17] == 2, f"{who}: M = {regs[17]}")
    return spheres, dists


def wait_for_result(client, timeout=60):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            r = client.read_input_registers(0, BLOCK, slave=1)
            if not r.isError() and u32(r.registers, 6) > 0 and r.registers[16] == 3:
                return r.registers
        except Exception:  # noqa: BLE001 - the daemon may still be starting
            pass
        time.sleep(0.2)
    raise Failure("no result with 3 spheres within the timeout")


class Plc:
    """pymodbus as a PLC would use it."""

    def __init__(self, port, daemon, timeout=60):
        self.c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
        end = time.monotonic() + timeout
        while not self.c.connect():  # the daemon opens the port once its pipeline is set up
            check(daemon.proc.poll() is None, f"sphered exited with {daemon.proc.returncode}")
            check(time.monotonic() < end, "pymodbus cannot connect")
            time.sleep(0.2)
        self.control = 0

    def status(self):
        r = self.c.read_input_registers(2, 1, slave=1)
        check(not r.isError(), f"status read: {r}")
        return r.registers[0]

    def seq(self):
        r = self.c.read_input_registers(6, 2, slave=1)
        return u32(r.registers, 0)

    def set_control(self, *bits):
        self.control = sum(1 << b for b in bits)
        r = self.c.write_register(0, self.control, slave=1)
        check(not r.isError(), f"write control: {r}")

    def wait(self, pred, what, timeout=10):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            s = self.status()
            if pred(s):
                return s
            time.sleep(0.005)
        raise Failure(f"timed out waiting for {what} (status {self.status():#06x})")


def bit(s, b):
    return bool(s & (1 << b))


def run_mbpoll(port, ref, count, word_order, table=3):
    """mbpoll decodes floats itself: -B selects ABCD (its default is CDAB)."""
    cmd = ["mbpoll", "-m", "tcp", "-p", str(port), "-a", "1", "-0", "-1", "-t", f"{table}:float",
           "-r", str(ref), "-c", str(count), "-o", "2"]
    if word_order == "ABCD":
        cmd.insert(-2, "-B")
    out = subprocess.run(cmd + ["127.0.0.1"], capture_output=True, text=True, timeout=20)
    check(out.returncode == 0, f"mbpoll failed: {out.stdout} {out.stderr}")
    vals = {}
    for line in out.stdout.splitlines():
        line = line.strip()
        if line.startswith("[") and "]:" in line:
            addr, v = line[1:].split("]:", 1)
            vals[int(addr)] = float(v.strip())
    return vals


@contextlib.contextmanager
def daemon_session(a, tmp, cfg_text):
    """A running daemon for one case, in the case's scratch directory: its log
    tail is printed when the case fails, and it is always killed at the end."""
    d = Daemon(a.sphered, cfg_text, tmp)
    try:
        yield d
    except Failure:
        sys.stderr.write(d.tail())
        raise
    finally:
        d.kill()


def stop_cleanly(d):
    rc, _ = d.stop()
    check(rc == 0, f"sphered exit code {rc}")


def case_word_order(a, tmp, word_order):
    port = free_port()
    with daemon_session(a, tmp, config(port, word_order)) as d:
        plc = Plc(port, d)
        wait_for_result(plc.c)
        # 1. pymodbus, FC04 and the FC03 mirror.
        check_block(plc.c.read_input_registers(0, BLOCK, slave=1).registers, word_order, "pymodbus FC04")
        check_block(plc.c.read_holding_registers(MIRROR, BLOCK, slave=1).registers, word_order, "pymodbus FC03 mirror")
        # 2. libmodbus program, FC04 and FC03.
        for fc, base in ((4, 0), (3, MIRROR)):
            out = subprocess.run([a.libmodbus_client, "127.0.0.1", str(port), str(fc), str(base), str(BLOCK)],
                                 capture_output=True, text=True, timeout=10)
            check(out.returncode == 0, f"libmodbus client: {out.stderr}")
            check_block([int(v) for v in out.stdout.split()], word_order, f"libmodbus FC{fc:02d}")
        # 3. mbpoll: sphere positions (input registers 20..43) and distances 84..87, its own decoding.
        for table, base in ((3, 0), (4, MIRROR)):
            vals = run_mbpoll(port, base + 20, 12, word_order, table)
            for i, truth in enumerate(SCENE):
                pos = [vals[base + 20 + 8 * i + 2 * k] for k in range(3)]
                err = math.dist(pos, truth)
                check(err < POS_TOL_MM, f"mbpoll table {table}: sphere {i} {pos} vs {truth}: {err:.3f} mm")
            dv = run_mbpoll(port, base + 84, 2, word_order, table)
            for j, dd in enumerate(expected_distances()):
                check(abs(dv[base + 84 + 2 * j] - dd) < DIST_TOL_MM, f"mbpoll distance {j}: {dv} vs {dd:.3f}")

        # 4. Trigger / ack handshake.
        plc.set_control(CB_TRIGGER_ENABLE)
        plc.wait(lambda s: bit(s, ST_READY), "trigger ready")
        time.sleep(0.3)  # results of frames already in the pipeline land
        seq0 = plc.seq()
        for tag in (11, 12, 13):
            done0 = bit(plc.status(), ST_DONE)
            check(not plc.c.write_register(1, tag, slave=1).isError(), "write tag")
            plc.set_control(CB_TRIGGER_ENABLE, CB_TRIGGER)
            s = plc.wait(lambda s: bit(s, ST_ACK) and not bit(s, ST_BUSY), "ack and not busy")
            check(bit(s, ST_RESULT_VALID), f"result valid after the trigger (status {s:#06x})")
            check(bit(s, ST_DONE) != done0, "inspection completed toggled")
            regs = plc.c.read_input_registers(0, BLOCK, slave=1).registers
            check(u32(regs, 6) == seq0 + 1 + (tag - 11), f"seq {u32(regs, 6)} after trigger {tag}")
            check(regs[100] == tag, f"trigger tag echo {regs[100]} != {tag}")
            check_block(regs, word_order, f"triggered result {tag}")
            plc.set_control(CB_TRIGGER_ENABLE)
            plc.wait(lambda s: not bit(s, ST_ACK) and bit(s, ST_READY), "ack dropped, ready again")
        time.sleep(0.3)
        check(plc.seq() == seq0 + 3, "no measurement without a trigger")

        # 5. Buffered mode, continuous: results queue and wait for the ack.
        plc.set_control(CB_BUFFER)
        s1 = plc.seq()
        time.sleep(1.0)  # 25 fps: the queue (depth 8) fills and overruns
        check(plc.seq() == s1 or plc.seq() == s1 + 1, "buffered: the shown result waits for its ack")
        plc.wait(lambda s: bit(s, ST_OVERRUN), "results overrun with a full queue")
        first = plc.seq()
        for k in range(1, 8):
            plc.set_control(CB_BUFFER, CB_ACK)
            plc.set_control(CB_BUFFER)
            check(plc.seq() == first + k, f"buffered: ack {k} shows seq {plc.seq()}, expected {first + k}")
        plc.set_control()
        plc.c.close()
        stop_cleanly(d)


def case_hostile(a, tmp):
    port = free_port()
    with daemon_session(a, tmp, config(port, "ABCD")) as d:
        plc = Plc(port, d)
        wait_for_result(plc.c)
        # A read whose MBAP length covers a hidden write of the control word.
        pdu = struct.pack(">BHH", 4, 0, 1) + struct.pack(">BHH", 6, 0, 1 << CB_TRIGGER_ENABLE)
        frame = struct.pack(">HHHB", 1, 0, len(pdu) + 1, 1) + pdu
        with socket.create_connection(("127.0.0.1", port), timeout=3) as s:
            s.sendall(frame)
            try:
                data = s.recv(1024)
            except ConnectionResetError:
                data = b""
            check(data == b"", f"smuggled frame got a reply {data!r} instead of a closed connection")
        r = plc.c.read_holding_registers(0, 1, slave=1)
        check(r.registers[0] == 0, f"the smuggled write was executed: control = {r.registers[0]}")
        check(not bit(plc.status(), ST_READY), "trigger mode was switched on by the smuggled write")

        # A silent client and a half-sent request do not delay another client.
        silent = socket.create_connection(("127.0.0.1", port))
        half = socket.create_connection(("127.0.0.1", port))
        half.sendall(struct.pack(">HHHB", 9, 0, 6, 1) + b"\x04")
        worst = 0.0
        for _ in range(50):
            t = time.monotonic()
            r = plc.c.read_input_registers(0, BLOCK, slave=1)
            worst = max(worst, time.monotonic() - t)
            check(not r.isError(), f"read failed: {r}")
        check(worst < 0.1, f"worst reply {worst * 1000:.1f} ms with a silent client connected")
        print(f"worst reply with a silent and a stalled client: {worst * 1000:.2f} ms")
        silent.close()
        half.close()

        # FC 0x11 names sphered, not the library.
        r = plc.c.execute(ReportSlaveIdRequest(slave=1))
        check(not r.isError() and b"LMB" not in r.identifier and b"sphered" in r.identifier,
              f"report server id: {r}")
        plc.c.close()
        stop_cleanly(d)


CASES = {
    "ABCD": lambda a, tmp: case_word_order(a, tmp, "ABCD"),
    "CDAB": lambda a, tmp: case_word_order(a, tmp, "CDAB"),
    "hostile": case_hostile,
}


def main():
    if shutil.which("mbpoll") is None:
        print("SKIP: mbpoll not installed")
        return 77
    return run_cases(CASES, "sphered-modbus-", extra_args=("--libmodbus-client",))


if __name__ == "__main__":
    sys.exit(main())
