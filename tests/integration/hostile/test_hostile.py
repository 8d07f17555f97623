#!/usr/bin/python3
"""Hostile and broken inputs against the real sphered binary (issue #15).

    test_hostile.py --sphered PATH --source-dir DIR CASE
Exit 0 = pass, 1 = fail, 77 = skipped.

Memory and time bounds are asserted, not eyeballed: every run gets an address
space limit (RLIMIT_AS, what `ulimit -v` sets) and a wall-clock timeout.
"""
import json
import os
import resource
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "daemon"))
from case_runner import Failure, check, free_port, run_cases  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
MiB = 1 << 20

BASE = """calibration:
  camera_matrix: [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]]
{image_size}
sphere:
  radius_mm: 10
"""


def corpus_dir(args):
    return os.path.join(args.source_dir, "tests", "data", "hostile")


def make_hostile(args, kind, out):
    subprocess.run(["/usr/bin/python3", os.path.join(corpus_dir(args), "make_hostile.py"), kind, out], check=True)


def limit_memory(mb):
    # AddressSanitizer reserves terabytes of address space for its shadow
    # memory, so an RLIMIT_AS cannot apply in the sanitizer tree (CMake sets
    # SPHERED_SANITIZED there); the memory bounds are asserted in the normal tree.
    def apply():
        if os.environ.get("SPHERED_SANITIZED") != "1":
            resource.setrlimit(resource.RLIMIT_AS, (mb * MiB, mb * MiB))
    return apply


def run(args, argv, mem_mb=1024, timeout=30, **kw):
    """Runs sphered to completion under an address-space limit; returns (rc, stdout, stderr, seconds)."""
    t0 = time.monotonic()
    p = subprocess.run([args.sphered] + argv, capture_output=True, text=True, timeout=timeout,
                       preexec_fn=limit_memory(mem_mb), **kw)
    return p.returncode, p.stdout, p.stderr, time.monotonic() - t0


def write(path, text):
    with open(path, "w") as f:
        f.write(text)
    return path




# ------------------------------------------------------------------ frames

EXPECT_FRAMES = {
    "a00_good.png": "ok",
    "a01_header_65535x65535.png": "65535x65535 (from the file header)",
    "a02_header_100000x100000.pgm": "100000x100000 (from the file header) exceeds the maximum 16384x16384",
    "a03_good.pgm": "ok",
    "a04_tiny_3x3.png": "too small",
    "a05_tiny_1x1.pgm": "too small",
    "a06_truncated.png": "corrupt PNG",
    "a07_garbage.png": "not a PNG or PGM/PPM",
    "a08_empty.png": "empty file",
    "a09_tiff.tif": "unsupported image format TIFF",
    "a10_jpeg.jpg": "unsupported image format JPEG",
    "a11_maxval0.pgm": "maxval 0",
    "a12_ascii_over_maxval.pgm": "99 > maxval",
    "a13_endless_digits.pgm": "corrupt P5 header",
    "a14_truncated.pgm": "truncated P5 data",
    "a16_good_rgb.ppm": "ok",
    "a17_good_16bit.png": "ok",
    "a18_bad_crc.png": "corrupt PNG",
    "a19_good_palette.png": "ok",
    "a20_header_16385x240.png": "16385x240 (from the file header) exceeds",
    "b00_fifo.png": "not a regular file",
    "b01_loop.png": "symbolic links",
    "b02_dev_zero.pgm": "not a regular file",
    "b03_dangling.png": "No such file",
    "bomb_20000x20000.png": "20000x20000 (from the file header) exceeds",
}


def frame_dir(args, tmp):
    d = os.path.join(tmp, "frames")
    shutil.copytree(os.path.join(corpus_dir(args), "frames"), d)
    make_hostile(args, "special", d)
    big = os.path.join(tmp, "large")
    make_hostile(args, "large", big)
    shutil.copy(os.path.join(big, "bomb_20000x20000.png"), d)
    return d


def check_lines(lines, expect):
    by_name = {}
    for ln in lines:
        j = json.loads(ln)
        check(j["frame"] not in by_name, f"{j['frame']}: two lines")
        by_name[j["frame"]] = j
    for name, want in expect.items():
        check(name in by_name, f"{name}: no line (skipped silently)")
        j = by_name[name]
        if want in ("ok", "no_sphere"):
            check(j["status"] == want, f"{name}: status {j['status']} {j.get('error', '')}, expected {want}")
        else:
            check(j["status"] == "error", f"{name}: status {j['status']}, expected an error line")
            check(want in j["error"], f"{name}: error '{j['error']}' does not say '{want}'")
            check("internal" not in j["error"], f"{name}: 'internal' error: {j['error']}")
    return by_name


def case_replay_corpus(args, tmp):
    """Every bad file its own error line, the run goes on, the size limit is read from the header:
    the 20000^2 PNG bomb and the 65535^2 / 100000^2 headers cost nothing under a 512 MB limit."""
    d = frame_dir(args, tmp)
    cfg = write(os.path.join(tmp, "c.yaml"), BASE.format(image_size=""))
    rc, out, err, secs = run(args, ["--config", cfg, "--replay", d], mem_mb=512, timeout=60)
    check(rc == 0, f"replay rc {rc}: {err[-2000:]}")
    lines = out.splitlines()
    # Every listed file (the directory b04 is not a frame) has one line.
    check(len(lines) == len(EXPECT_FRAMES) + 1, f"{len(lines)} lines for {len(EXPECT_FRAMES) + 1} files")
    by_name = check_lines(lines, EXPECT_FRAMES)
    check("a15_wrong_size_16x16.png" in by_name, "a15 missing")
    check(secs < 20, f"replay of the corpus took {secs:.1f} s")
    print(f"replay: {len(lines)} lines in {secs:.2f} s under a 512 MB address-space limit")


def case_replay_calibrated_size(args, tmp):
    """With calibration.image_size the exact size is checked from the header, before decoding."""
    d = frame_dir(args, tmp)
    cfg = write(os.path.join(tmp, "c.yaml"), BASE.format(image_size="  image_size: [320, 240]"))
    rc, out, err, _ = run(args, ["--config", cfg, "--replay", d], mem_mb=512, timeout=60)
    check(rc == 0, f"replay rc {rc}: {err[-2000:]}")
    expect = dict(EXPECT_FRAMES)
    for k in ("a01_header_65535x65535.png", "a02_header_100000x100000.pgm", "a20_header_16385x240.png",
              "bomb_20000x20000.png", "a04_tiny_3x3.png", "a05_tiny_1x1.pgm", "a11_maxval0.pgm",
              "a12_ascii_over_maxval.pgm"):
        expect[k] = "wrong frame size"
    expect["a15_wrong_size_16x16.png"] = "wrong frame size 16x16 (from the file header), calibration is for 320x240"
    check_lines(out.splitlines(), expect)


def case_folder_backend(args, tmp):
    """The live daemon's folder backend: the same files, error frames counted, never 'internal', never a throw."""
    d = frame_dir(args, tmp)
    out = os.path.join(tmp, "out.jsonl")
    cfg = write(os.path.join(tmp, "c.yaml"), BASE.format(image_size="") + f"""
camera:
  backend: folder
  fps: 10
  frame_timeout_ms: 60000
  reopen_after_ms: 600000
  folder:
    path: {d}
    loop: false
output:
  jsonl: {out}
""")
    errf = open(os.path.join(tmp, "err.txt"), "w")
    p = subprocess.Popen([args.sphered, "--config", cfg], stderr=errf, text=True, preexec_fn=limit_memory(1024))
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            time.sleep(0.2)
            check(p.poll() is None, f"daemon exited {p.returncode}")
            if "one pass over" in open(os.path.join(tmp, "err.txt")).read():
                time.sleep(0.5)
                break
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
        errf.close()
    err = open(os.path.join(tmp, "err.txt")).read()
    check(p.returncode == 0, f"rc {p.returncode}: {err[-2000:]}")
    check("threw" not in err and "internal" not in err, f"a frame threw: {err[-2000:]}")
    # The one-frame hand-off drops a frame when measuring is slower than
    # camera.fps (counted): every file has a line unless counted as dropped.
    final = [ln for ln in err.splitlines() if "final stats" in ln][-1]
    dropped = int(final.split("dropped=")[1].split()[0])
    with open(out) as f:
        lines = f.read().splitlines()
    check(len(lines) + dropped == len(EXPECT_FRAMES) + 1, f"{len(lines)} lines + {dropped} dropped for 26 files")
    names = {json.loads(ln)["frame"] for ln in lines}
    check_lines(lines, {k: v for k, v in EXPECT_FRAMES.items() if k in names})
    check(dropped <= 5, f"{dropped} frames dropped at 10 fps")


# ------------------------------------------------------------------ configs

CONFIG_RULES = {
    "nonscalar_key_top.yaml": "keys must be plain scalars",
    "nonscalar_key_nested.yaml": "sphere.<key at line 6>",
    "duplicate_radius.yaml": "'sphere.radius_mm' = '-3': given twice in one mapping: line 5 and line 6",
    "duplicate_modbus.yaml": "given twice in one mapping: line 6 and line 8",
    "two_documents.yaml": "a second YAML document starts at line 7",
    "dist_1e10.yaml": "physically implausible calibration",
    "dist_folds.yaml": "folds inside the image",
    "sim_65535.yaml": "integers in [16, 16384]",
    "sim_9000.yaml": "at most 8192 px a side with camera.backend sim",
    "image_size_16385.yaml": "integers in [16, 16384]",
    "spheres_65.yaml": "'camera.sim.spheres' = <a list of 65 entries>: at most 64 entries",
    "alias_bomb.yaml": "more than 100000 values",
    "deep_nesting.yaml": "YAML syntax error",
    "cyclic_alias.yaml": "nested deeper than 32 levels",
    "null_key.yaml": "keys must be plain scalars",
    "spheres_1500000.yaml": "at most 65536 (64 KiB) are read",
    "string_50MB.yaml": "at most 65536 (64 KiB) are read",
    "string_50KB.yaml": "(50002 characters): unknown key",
    "spheres_flow_20000.yaml": "<a list of 20000 entries>: at most 64 entries",
}


def check_config_fails(args, cfg, rule, tmp):
    rc, out, err, secs = run(args, ["--config", cfg, "--check-config"], mem_mb=512, timeout=10)
    name = os.path.basename(cfg)
    check(rc == 2, f"{name}: rc {rc}, expected 2: {err[-500:]}")
    check(rule in err, f"{name}: message does not say '{rule}': {err[-800:]}")
    check(len(err) < 2000, f"{name}: {len(err)} characters on stderr (values must be cut)")
    # 1 s is the target; a shared CI machine gets some slack.
    check(secs < 3.0, f"{name}: took {secs:.2f} s")
    return secs


def case_configs(args, tmp):
    """Every hostile config: exit 2 naming key, value and rule, fast, under a 512 MB address-space limit."""
    big = os.path.join(tmp, "large")
    make_hostile(args, "large", big)
    times = []
    for name, rule in CONFIG_RULES.items():
        path = os.path.join(corpus_dir(args), "configs", name)
        if not os.path.exists(path):
            path = os.path.join(big, name)
        times.append((check_config_fails(args, path, rule, tmp), name))
    print(f"{len(CONFIG_RULES)} hostile configs: exit 2; slowest: " +
          ", ".join(f"{n} {t:.2f} s" for t, n in sorted(times, reverse=True)[:3]))


def case_config_special_files(args, tmp):
    """FIFOs, devices and directories as --config or calibration_file: 'not a regular file', no hang, no read."""
    fifo = os.path.join(tmp, "cfg.fifo")
    os.mkfifo(fifo)
    for target, what in ((fifo, "a FIFO"), ("/dev/zero", "a device"), ("/dev/urandom", "a device"), (tmp, "a directory")):
        check_config_fails(args, target, f"'--config' = '{target}': not a regular file ({what})", tmp)
        cfg = write(os.path.join(tmp, "c.yaml"), f"calibration_file: {target}\nsphere:\n  radius_mm: 10\n")
        check_config_fails(args, cfg, f"not a regular file ({what})", tmp)


# ------------------------------------------------------------------ Modbus

class Mb:
    """A minimal Modbus TCP client on a raw socket (FC04, FC06), so each test controls the connection itself."""

    def __init__(self, port, host="127.0.0.1", family=socket.AF_INET):
        self.s = socket.socket(family, socket.SOCK_STREAM)
        self.s.settimeout(3)
        self.s.connect((host, port))
        self.tid = 0

    def request(self, pdu):
        self.tid += 1
        self.s.sendall(struct.pack(">HHHB", self.tid, 0, len(pdu) + 1, 1) + pdu)
        head = self.recv_exact(7)
        tid, _, length, _ = struct.unpack(">HHHB", head)
        body = self.recv_exact(length - 1)
        check(tid == self.tid, "transaction id mismatch")
        return body

    def recv_exact(self, n):
        b = b""
        while len(b) < n:
            chunk = self.s.recv(n - len(b))
            if not chunk:
                raise ConnectionError("closed by the server")
            b += chunk
        return b

    def read_input(self, addr, count):
        body = self.request(struct.pack(">BHH", 4, addr, count))
        check(body[0] == 4, f"FC04 exception {body.hex()}")
        return list(struct.unpack(f">{count}H", body[2:2 + 2 * count]))

    def write_holding(self, addr, value):
        """Returns 0 on success, else the exception code."""
        body = self.request(struct.pack(">BHH", 6, addr, value))
        return 0 if body[0] == 6 else body[1]

    def close(self):
        self.s.close()


RUNNING, CAMERA_OK, RESULT_VALID, BUSY, TRIGGER_READY = 0, 1, 3, 4, 5
OFFLINE, RESULT_STALE, OUTPUT_FAILING = 11, 12, 13


def bits(status):
    return {b for b in range(16) if status >> b & 1}


class Daemon:
    def __init__(self, args, tmp, modbus_extra="", camera=None, output=""):
        self.port = free_port()
        camera = camera or """camera:
  backend: sim
  fps: 20
  frame_timeout_ms: 500
  sim:
    supersample: 2
    noise_sigma: 1
    spheres: [{center_mm: [5, -3, 250]}]
"""
        cfg = write(os.path.join(tmp, "daemon.yaml"), BASE.format(image_size="  image_size: [320, 240]") + camera + f"""
modbus:
  enabled: true
  port: {self.port}
{modbus_extra}
output:
  stats_interval_s: 1
{output}
""")
        # stderr to a file: a pipe nobody reads would fill and stall the daemon.
        self.err_path = os.path.join(tmp, "daemon.err")
        self.errf = open(self.err_path, "w")
        self.p = subprocess.Popen([args.sphered, "--config", cfg], stderr=self.errf, text=True,
                                  preexec_fn=limit_memory(1024))
        deadline = time.monotonic() + 15
        while True:
            if self.p.poll() is not None:
                raise Failure(f"daemon exited {self.p.returncode}: {open(self.err_path).read()[-2000:]}")
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.5).close()
                break
            except OSError:
                check(time.monotonic() < deadline, "modbus port never opened")
                time.sleep(0.1)

    def status(self):
        c = Mb(self.port)
        try:
            regs = c.read_input(0, 8)
        finally:
            c.close()
        return bits(regs[2]), regs[6] << 16 | regs[7]

    def wait_bits(self, want, absent=(), seconds=10):
        deadline = time.monotonic() + seconds
        while True:
            b, seq = self.status()
            if set(want) <= b and not (set(absent) & b):
                return b, seq
            check(time.monotonic() < deadline, f"status bits {sorted(b)}: want {sorted(want)} without {sorted(absent)}")
            time.sleep(0.05)

    def stop(self):
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        try:
            self.p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
        self.errf.close()
        return self.p.returncode, open(self.err_path).read()


def with_daemon(fn, **kw):
    def case(args, tmp):
        d = Daemon(args, tmp, **kw)
        try:
            fn(args, tmp, d)
        finally:
            rc, err = d.stop()
        check(rc == 0, f"daemon rc {rc}: {err[-2000:]}")
    return case


def offline_latched(args, tmp, d):
    """Offline is latched (not tied to the writer's session): it stays after the writer leaves, and while it is
    set result valid is 0 and result stale is 1, so the stale registers never look fresh."""
    d.wait_bits({RUNNING, CAMERA_OK, RESULT_VALID}, {RESULT_STALE})
    w = Mb(d.port)
    check(w.write_holding(0, 0x10) == 0, "loopback write of HR0 = 0x10 refused")
    w.close()  # the writer leaves
    b, seq0 = d.wait_bits({OFFLINE, RESULT_STALE}, {RESULT_VALID}, seconds=3)
    time.sleep(1.5)
    b, seq1 = d.status()
    check({OFFLINE, RESULT_STALE} <= b and RESULT_VALID not in b, f"after 1.5 s: bits {sorted(b)}")
    check(seq1 == seq0, f"offline but the sequence moved {seq0} -> {seq1}")
    w = Mb(d.port)
    check(w.write_holding(0, 0) == 0, "clearing offline refused")
    w.close()
    d.wait_bits({RESULT_VALID}, {OFFLINE, RESULT_STALE}, seconds=5)


def trigger_mode_stale(args, tmp, d):
    """Switching to trigger mode: the last continuous result does not answer a trigger, so it is stale until one does."""
    d.wait_bits({RESULT_VALID}, {RESULT_STALE})
    c = Mb(d.port)
    check(c.write_holding(0, 0x01) == 0, "trigger enable refused")
    b, _ = d.wait_bits({RESULT_STALE, TRIGGER_READY}, {RESULT_VALID}, seconds=3)
    check(c.write_holding(0, 0x03) == 0, "trigger refused")
    d.wait_bits({RESULT_VALID}, {RESULT_STALE, BUSY}, seconds=5)
    c.write_holding(0, 0x01)
    c.close()


def stalled_camera(args, tmp, d):
    """A camera that stops (folder, one pass): after camera.frame_timeout_ms the result is stale, valid 0."""
    d.wait_bits({RESULT_STALE}, {RESULT_VALID, CAMERA_OK}, seconds=10)


def folder_camera(args, tmp):
    src = os.path.join(corpus_dir(args), "frames")
    d = os.path.join(tmp, "good")
    os.makedirs(d)
    for n in ("a00_good.png", "a03_good.pgm"):
        shutil.copy(os.path.join(src, n), d)
    return f"""camera:
  backend: folder
  fps: 10
  frame_timeout_ms: 300
  reopen_after_ms: 600000
  folder:
    path: {d}
    loop: false
"""


def case_modbus_stalled(args, tmp):
    with_daemon(stalled_camera, camera=folder_camera(args, tmp))(args, tmp)


def case_modbus_write_default_loopback(args, tmp):
    """write_allow unset = loopback only: a client on another address of this host reads, but its write is
    refused with exception 01; the loopback client may write."""
    addr = None
    try:
        out = subprocess.run(["hostname", "-I"], capture_output=True, text=True).stdout.split()
        addr = next((a for a in out if "." in a and not a.startswith("127.")), None)
    except OSError:
        pass
    if not addr:
        print("no non-loopback IPv4 address on this host")
        sys.exit(77)

    def body(args, tmp, d):
        far = Mb(d.port, host=addr)
        far.read_input(0, 4)
        check(far.write_holding(0, 0x10) == 1, "a non-loopback client could write with write_allow unset")
        far.close()
        near = Mb(d.port)
        check(near.write_holding(3, 7) == 0, "loopback write refused")
        near.close()
    with_daemon(body, modbus_extra="  listen: 0.0.0.0")(args, tmp)


def mapped_allow(args, tmp, d):
    """allow: ['::ffff:127.0.0.1/128'] matches the IPv4 peer 127.0.0.1 (plain and as a mapped peer on '::')."""
    c = Mb(d.port)
    check(c.read_input(0, 1) == [0x5350], "magic")
    c.close()


def case_modbus_mapped_allow(args, tmp):
    with_daemon(mapped_allow, modbus_extra="  listen: '::'\n  allow: ['::ffff:127.0.0.1/128']")(args, tmp)


def eviction(args, tmp, d):
    """All slots taken (max_clients 2): a new client evicts the connection idle longest (>= 1 s); a client that
    polls faster is never the one evicted."""
    fast, idle = Mb(d.port), Mb(d.port)
    t_end = time.monotonic() + 1.3
    while time.monotonic() < t_end:
        fast.read_input(0, 1)
        time.sleep(0.1)
    new = Mb(d.port)
    check(new.read_input(0, 1) == [0x5350], "the new client was not served")
    check(fast.read_input(0, 1) == [0x5350], "the busy client was evicted")
    idle.s.settimeout(2)
    try:
        data = idle.s.recv(1)
        check(data == b"", "the idle connection was not closed")
    except ConnectionResetError:
        pass
    # Nobody idle long enough: a fourth client is refused, nobody evicted.
    extra = Mb(d.port)
    try:
        extra.read_input(0, 1)
        raise Failure("a client was evicted although every connection was busy")
    except (ConnectionError, OSError):
        pass
    check(new.read_input(0, 1) == [0x5350] and fast.read_input(0, 1) == [0x5350], "served clients lost")
    for c in (fast, idle, new, extra):
        c.close()


def closed_peer_reaped(args, tmp, d):
    """max_clients 1: a peer that closed, not yet noticed by the poll loop, does not hold the slot."""
    for _ in range(20):
        a = Mb(d.port)
        a.read_input(0, 1)
        a.close()
        b = Mb(d.port)  # at once: the server may not have read a's FIN yet
        check(b.read_input(0, 1) == [0x5350], "refused: a closed peer still held the only slot")
        b.close()


def half_close(args, tmp, d):
    """A request followed by shutdown(SHUT_WR) is answered before the server closes."""
    s = socket.create_connection(("127.0.0.1", d.port), timeout=3)
    s.sendall(struct.pack(">HHHBBHH", 7, 0, 6, 1, 4, 0, 2) + struct.pack(">HHHBBHH", 8, 0, 6, 1, 4, 1, 1))
    s.shutdown(socket.SHUT_WR)
    data = b""
    while True:
        chunk = s.recv(4096)
        if not chunk:
            break
        data += chunk
    s.close()
    check(len(data) == 13 + 11, f"{len(data)} bytes of replies after the half-close: {data.hex()}")
    check(data[:2] == b"\x00\x07" and data[13:15] == b"\x00\x08", "replies out of order")


def keepalive(args, tmp, d):
    """Dead peers (no FIN, no RST) are found by TCP keepalive: the server's socket carries the keepalive timer."""
    c = Mb(d.port)
    c.read_input(0, 1)
    out = subprocess.run(["ss", "-tnoH", "state", "established", f"( sport = :{d.port} )"],
                         capture_output=True, text=True).stdout
    c.close()
    check("keepalive" in out, f"no keepalive timer on the server socket: {out}")


def output_failing(args, tmp, d):
    """output.jsonl on a full disk (/dev/full): status bit 13 set, counted."""
    d.wait_bits({OUTPUT_FAILING, RESULT_VALID}, seconds=10)
    time.sleep(1.2)


def case_jsonl_daemon_write_failure(args, tmp):
    d = Daemon(args, tmp, output="  jsonl: /dev/full")
    try:
        output_failing(args, tmp, d)
    finally:
        rc, err = d.stop()
    check(rc == 0, f"rc {rc}")
    check(err.count("write failed") == 1, f"write failure logged {err.count('write failed')} times, expected once")
    final = [ln for ln in err.splitlines() if "final stats" in ln]
    check(final, "no final stats")
    n = int(final[-1].split("output_write_errors=")[1].split()[0])
    check(n >= 5, f"output_write_errors={n}")
    print(f"daemon: {n} failed lines counted, one log line")


def good_frames(args, tmp, n=5):
    d = os.path.join(tmp, "good")
    os.makedirs(d, exist_ok=True)
    for i in range(n):
        shutil.copy(os.path.join(corpus_dir(args), "frames", "a00_good.png"), os.path.join(d, f"f{i:02d}.png"))
    return d


def case_replay_full_disk(args, tmp):
    """--output /dev/full: rc 1 at the first line, which the message names."""
    cfg = write(os.path.join(tmp, "c.yaml"), BASE.format(image_size=""))
    rc, out, err, _ = run(args, ["--config", cfg, "--replay", good_frames(args, tmp), "--output", "/dev/full"])
    check(rc == 1, f"rc {rc}: {err[-1000:]}")
    check("writing line 1 (f00.png)" in err and "No space left on device" in err, err[-1000:])


def case_replay_closed_pipe(args, tmp):
    """The reader of replay's stdout goes away: a message and rc 1, not death by SIGPIPE (rc 141)."""
    cfg = write(os.path.join(tmp, "c.yaml"), BASE.format(image_size=""))
    r, w = os.pipe()
    os.close(r)  # nobody will ever read
    p = subprocess.run([args.sphered, "--config", cfg, "--replay", good_frames(args, tmp)], stdout=w,
                       stderr=subprocess.PIPE, text=True, timeout=30)
    os.close(w)
    check(p.returncode == 1, f"rc {p.returncode} (SIGPIPE is -13 / 141): {p.stderr[-1000:]}")
    check("broken pipe" in p.stderr and "line 1" in p.stderr, p.stderr[-1000:])


CASES = {
    "replay_corpus": case_replay_corpus,
    "replay_calibrated_size": case_replay_calibrated_size,
    "folder_backend": case_folder_backend,
    "configs": case_configs,
    "config_special_files": case_config_special_files,
    "modbus_offline_latched": with_daemon(offline_latched),
    "modbus_trigger_stale": with_daemon(trigger_mode_stale),
    "modbus_stalled": case_modbus_stalled,
    "modbus_write_default_loopback": case_modbus_write_default_loopback,
    "modbus_mapped_allow": case_modbus_mapped_allow,
    "modbus_eviction": with_daemon(eviction, modbus_extra="  max_clients: 2"),
    "modbus_closed_peer_reaped": with_daemon(closed_peer_reaped, modbus_extra="  max_clients: 1"),
    "modbus_half_close": with_daemon(half_close),
    "modbus_keepalive": with_daemon(keepalive),
    "jsonl_daemon_write_failure": case_jsonl_daemon_write_failure,
    "replay_full_disk": case_replay_full_disk,
    "replay_closed_pipe": case_replay_closed_pipe,
}

if __name__ == "__main__":
    sys.exit(run_cases(CASES, "sphered-hostile-"))
