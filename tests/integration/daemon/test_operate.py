#!/usr/bin/python3
"""Operating the real sphered binary: configuration reload (SIGHUP), SIGUSR1,
journald priorities, the JSON Lines contract (schema, seq, rotation, UTF-8)
and the register map export.

    test_operate.py --sphered PATH --source-dir DIR CASE
Exit 0 = pass, 1 = fail, 77 = skipped.
"""
import csv
import io
import json
import os
import re
import signal
import subprocess
import sys
import time

from case_runner import Failure, check, load_schema, run_cases
from test_daemon import Daemon, NotifySocket, free_port, read_input_registers, sim_config


def read_lines(path):
    with open(path, "rb") as f:
        raw = f.read()
    out = []
    for n, line in enumerate(raw.split(b"\n")[:-1]):
        try:
            out.append(json.loads(line.decode("utf-8")))  # strict: invalid UTF-8 fails here
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise Failure(f"{path} line {n + 1} is not valid UTF-8 JSON ({e}): {line[:200]!r}")
    return out


def validate_all(validator, lines, what):
    check(lines, f"{what}: no lines")
    for n, rec in enumerate(lines):
        errors = sorted(validator.iter_errors(rec), key=str)
        check(not errors, f"{what} line {n + 1} violates docs/jsonl.schema.json: {errors[0].message if errors else ''}"
              f"\n{json.dumps(rec)[:400]}")


def wait_until(pred, seconds, what, d=None):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if pred():
            return
        if d is not None and d.proc.poll() is not None:
            raise Failure(f"sphered exited ({d.proc.returncode}) while waiting for {what}; stderr:\n" + d.stderr())
        time.sleep(0.1)
    raise Failure(f"timed out waiting for {what}" + ("; stderr:\n" + d.stderr() if d else ""))


def lines_in(path):
    if not os.path.exists(path):
        return []
    with open(path, "rb") as f:
        return [json.loads(l) for l in f.read().split(b"\n")[:-1]]


# --- cases --------------------------------------------------------------------

def case_reload(a, tmp):
    """SIGHUP: a threshold changes the results visibly, a camera change is named
    as needing a restart, a bad file is refused and the daemon keeps measuring;
    SIGUSR1 logs stats and changes nothing; SIGTERM then exits 0 with final stats."""
    out = os.path.join(tmp, "out.jsonl")
    base = sim_config(output=f"  jsonl: {out}")
    notify = NotifySocket(os.path.join(tmp, "notify.sock"))
    d = Daemon(a.sphered, base, tmp, notify=notify)
    try:
        check(notify.wait_for("READY", 15), "no READY=1; stderr:\n" + d.stderr())
        wait_until(lambda: len(lines_in(out)) >= 5, 10, "5 lines", d)
        first = lines_in(out)
        check(all(r["spheres"] and r["spheres"][0]["valid"] for r in first[:5]),
              f"spheres not valid before the reload: {first[0]}")
        # 1. A threshold no fit can meet, and a camera change (needs a restart).
        with open(d.config, "w") as f:
            f.write(base.replace("  fps: 20", "  fps: 10") + "fit:\n  max_rms_px: 0.001\n")
        n0 = len(lines_in(out))
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: "reload: applied" in d.stderr(), 5, "'reload: applied'", d)
        err = d.stderr()
        check("fit" in [l for l in err.splitlines() if "reload: applied" in l][-1], "fit not among the applied changes:\n" + err)
        check(re.search(r"reload: camera changed: needs a restart", err), "camera change not named as needing a restart:\n" + err)
        wait_until(lambda: any(not r["spheres"][0]["valid"] for r in lines_in(out)[n0:] if r["spheres"]), 5,
                   "a sphere rejected under the new fit.max_rms_px", d)
        rejected = [r for r in lines_in(out)[n0:] if r["spheres"] and not r["spheres"][0]["valid"]]
        check("rms" in rejected[-1]["spheres"][0]["reason"], f"reason does not name the fit rms: {rejected[-1]}")
        check(notify.wait_for("RELOADING", 1), "no RELOADING=1 sent")
        # Camera kept running: the frame counter went on, no new start.
        check(err.count("camera: starting") == 1, "the camera was restarted by the reload:\n" + err)
        # 2. A bad file: refused, old configuration kept, still measuring.
        with open(d.config, "w") as f:
            f.write(base.replace("radius_mm: 10", "radius_mm: -3"))
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: "keeping the running configuration" in d.stderr(), 5, "the refusal", d)
        err = d.stderr()
        bad = [l for l in err.splitlines() if "keeping the running configuration" in l][-1]
        check("sphere.radius_mm" in bad and "-3" in bad, f"refusal does not name key and value: {bad}")
        n1 = len(lines_in(out))
        time.sleep(1.0)
        later = lines_in(out)[n1:]
        check(len(later) >= 5, f"only {len(later)} lines in 1 s after the refused reload")
        check(all(not r["spheres"][0]["valid"] for r in later if r["spheres"]),
              "the refused file changed the thresholds in effect")
        # 3. SIGUSR1: a stats line, nothing else.
        d.proc.send_signal(signal.SIGUSR1)
        wait_until(lambda: "stats (SIGUSR1)" in d.stderr(), 5, "the SIGUSR1 stats line", d)
        time.sleep(0.3)
        check(d.proc.poll() is None, f"SIGUSR1 killed sphered (rc {d.proc.returncode})")
        # 4. Back to the original: spheres valid again.
        with open(d.config, "w") as f:
            f.write(base)
        n2 = len(lines_in(out))
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: any(r["spheres"] and r["spheres"][0]["valid"] for r in lines_in(out)[n2 + 2:]), 5,
                   "valid spheres after reloading the original file", d)
        rc, _ = d.stop()
        err = d.stderr()
        check(rc == 0, f"exit code {rc} after SIGTERM; stderr:\n" + err)
        check(len([l for l in err.splitlines() if "final stats:" in l]) == 1, "no final stats line:\n" + err)
        seqs = [r["seq"] for r in lines_in(out)]
        check(seqs == list(range(len(seqs))), "seq is not 0, 1, 2, ... within the file")
    finally:
        d.kill()
        notify.close()


def case_jsonl_schema_seq_rotation(a, tmp):
    """The live daemon's lines validate against docs/jsonl.schema.json; a
    restart appends with seq continuing; output.jsonl_max_mb rotates into
    .1 .. .keep and never more."""
    v = load_schema(a)
    out = os.path.join(tmp, "out.jsonl")
    cfg = sim_config(fps=40, output=f"  jsonl: {out}\n  jsonl_max_mb: 0.01\n  jsonl_keep: 2")
    runs = []

    def last_seq():
        for p in (out, out + ".1"):
            recs = lines_in(p) if os.path.exists(p) else []
            if recs:
                return recs[-1]["seq"]
        return -1

    for run in range(2):
        start = last_seq()
        d = Daemon(a.sphered, cfg, tmp)
        try:
            # About 16 lines fit in 10 kB: 40 lines rotate at least twice in this run.
            wait_until(lambda: last_seq() >= start + 40, 30, f"40 lines in run {run}", d)
            rc, _ = d.stop()
            check(rc == 0, f"rc {rc}; stderr:\n" + d.stderr())
        finally:
            d.kill()
        check(not os.path.exists(out + ".3"), "more than jsonl_keep rotated files")
        sets = []
        for p in (out + ".2", out + ".1", out):
            size = os.path.getsize(p)
            check(size <= 0.01 * 1024 * 1024, f"{p} is {size} bytes, above jsonl_max_mb")
            sets += read_lines(p)
        validate_all(v, sets, f"output.jsonl run {run}")
        seqs = [r["seq"] for r in sets]
        check(seqs == sorted(seqs) and len(set(seqs)) == len(seqs) and seqs[-1] - seqs[0] == len(seqs) - 1,
              f"seq not contiguous and increasing over .2 .1 and the file (run {run})")
        runs.append(sets)
        r0 = sets[-1]
        check("frame" not in r0, "live camera line carries a 'frame' key (must be omitted)")
        check(r0["frame_id"] >= 0 and r0["version"], "frame_id / version missing")
    check(runs[0][-1]["run_id"] != runs[1][-1]["run_id"], "two runs share a run_id")
    check(runs[1][0]["seq"] > runs[0][-1]["seq"] or runs[1][-1]["seq"] > runs[0][-1]["seq"],
          "seq restarted after the restart")
    # A restart appends: seq goes on from the last line of the first run.
    with open(out, "rb") as f:
        tail = [json.loads(l) for l in f.read().split(b"\n")[:-1]]
    check(all(b["seq"] == a_["seq"] + 1 for a_, b in zip(tail, tail[1:])), "seq not consecutive in the file")


def case_restart_appends_seq(a, tmp):
    """Without rotation: two runs appended to one file; seq unique in the file,
    the time stamp is the frame's, within the run's wall-clock span."""
    v = load_schema(a)
    out = os.path.join(tmp, "out.jsonl")
    cfg = sim_config(output=f"  jsonl: {out}")
    spans = []
    for run in range(2):
        t0 = time.time()
        d = Daemon(a.sphered, cfg, tmp)
        try:
            n = len(lines_in(out))
            wait_until(lambda: len(lines_in(out)) >= n + 5, 15, "5 lines", d)
            rc, _ = d.stop()
            check(rc == 0, f"rc {rc}")
        finally:
            d.kill()
        spans.append((t0, time.time()))
    lines = read_lines(out)
    validate_all(v, lines, "appended output.jsonl")
    seqs = [r["seq"] for r in lines]
    check(seqs == list(range(len(seqs))), f"seq not unique and consecutive across the restart: {seqs}")
    ids = [r["run_id"] for r in lines]
    check(len(set(ids)) == 2, f"expected 2 run ids, got {len(set(ids))}")
    import datetime
    for r in lines:
        t = datetime.datetime.strptime(r["time"], "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=datetime.timezone.utc).timestamp()
        check(any(s - 1 <= t <= e + 1 for s, e in spans), f"time {r['time']} outside both runs")


def case_replay_schema_non_utf8(a, tmp):
    """--replay output validates against the schema, also for a file whose name
    is not UTF-8 (escaped as U+FFFD) and a corrupt file (an error line)."""
    v = load_schema(a)
    imgs = os.path.join(tmp, "frames")
    os.makedirs(imgs)
    # Frames from the simulator, written by the daemon's own folder-free path:
    # render via the sim backend's truth is not needed; one real PNG is enough.
    import zlib, struct
    w, h = 320, 240
    rows = b""
    for y in range(h):
        row = bytearray([0])
        for x in range(w):
            row.append(220 if (x - 160) ** 2 + (y - 120) ** 2 < 40 ** 2 else 30)
        rows += bytes(row)
    def chunk(t, d):
        c = struct.pack(">I", len(d)) + t + d
        return c + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)) + \
        chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")
    with open(os.path.join(os.fsencode(imgs), b"a_sph\xe9re.png"), "wb") as f:  # Latin-1 name
        f.write(png)
    with open(os.path.join(imgs, "b_ok.png"), "wb") as f:
        f.write(png)
    with open(os.path.join(os.fsencode(imgs), b"c_bad\xff\xfe.png"), "wb") as f:
        f.write(b"not a png")
    cfg = os.path.join(tmp, "replay.yaml")
    with open(cfg, "w") as f:
        f.write(sim_config())
    out = os.path.join(tmp, "replay.jsonl")
    r = subprocess.run([a.sphered, "--config", cfg, "--replay", imgs, "--output", out], capture_output=True,
                       timeout=60)
    check(r.returncode == 0, f"replay rc {r.returncode}: {r.stderr.decode(errors='replace')}")
    lines = read_lines(out)
    check(len(lines) == 3, f"{len(lines)} lines for 3 files")
    validate_all(v, lines, "replay output")
    check(lines[0]["frame"] == "a_sph\ufffdre.png", f"non-UTF-8 name not escaped as U+FFFD: {lines[0]['frame']!r}")
    check(lines[2]["frame"] == "c_bad\ufffd\ufffd.png" and lines[2]["status"] == "error", f"{lines[2]}")
    check(lines[1]["status"] == "ok" and lines[1]["spheres"], f"the readable frame was not measured: {lines[1]}")
    check([r["seq"] for r in lines] == [0, 1, 2] and [r["frame_id"] for r in lines] == [0, 1, 2], "seq / frame_id")
    check(len({r["run_id"] for r in lines}) == 1, "one replay, several run ids")


def case_journald_priorities(a, tmp):
    """With stderr on the journal (JOURNAL_STREAM = stderr's device:inode) each
    line starts with its syslog priority; otherwise lines carry a time stamp."""
    cfg = os.path.join(tmp, "bad.yaml")
    with open(cfg, "w") as f:
        f.write(sim_config().replace("radius_mm: 10", "radius_mm: -3"))
    errp = os.path.join(tmp, "stderr.log")
    with open(errp, "w") as err:
        st = os.fstat(err.fileno())
        env = dict(os.environ, JOURNAL_STREAM=f"{st.st_dev}:{st.st_ino}")
        r = subprocess.run([a.sphered, "--config", cfg, "--check-config"], stderr=err, env=env, timeout=20)
    check(r.returncode == 2, f"rc {r.returncode}")
    with open(errp) as f:
        text = f.read()
    check(text.startswith("<3>[error] "), f"error line without <3> priority: {text!r}")
    # A live run: info lines <6>, and a warning <4> (camera stalls: frame timeout).
    good = os.path.join(tmp, "good.yaml")
    with open(good, "w") as f:
        f.write(sim_config())
    with open(errp, "w") as err:
        st = os.fstat(err.fileno())
        env = dict(os.environ, JOURNAL_STREAM=f"{st.st_dev}:{st.st_ino}")
        p = subprocess.Popen([a.sphered, "--config", good], stderr=err, env=env)
        time.sleep(2.0)
        p.send_signal(signal.SIGTERM)
        check(p.wait(timeout=10) == 0, "rc after SIGTERM")
    with open(errp) as f:
        lines = f.read().splitlines()
    check(lines and all(re.match(r"^<[0-7]>\[\w+\] ", l) for l in lines), f"line without priority: {lines[:3]}")
    check(any(l.startswith("<6>[info] final stats:") for l in lines), "final stats not at priority 6")
    # JOURNAL_STREAM naming another stream (a child's redirected stderr): plain lines.
    with open(errp, "w") as err:
        env = dict(os.environ, JOURNAL_STREAM="1:1")
        subprocess.run([a.sphered, "--config", cfg, "--check-config"], stderr=err, env=env, timeout=20)
    with open(errp) as f:
        text = f.read()
    check(re.match(r"^\d{4}-\d\d-\d\dT", text), f"not a time-stamped line when stderr is not the journal: {text!r}")


def case_reload_modbus_allow(a, tmp):
    """SIGHUP applies modbus.allow live: an open connection the new list refuses
    is closed, new ones are refused; a changed port is named as needing a restart
    and the old port keeps serving; allowing again lets the client back in."""
    import socket
    import struct
    port = free_port()
    base = sim_config()
    cfg = lambda allow, p=port: base + f"modbus:\n  enabled: true\n  listen: 127.0.0.1\n  port: {p}\n  allow: {allow}\n"
    notify = NotifySocket(os.path.join(tmp, "notify.sock"))
    d = Daemon(a.sphered, cfg("[127.0.0.1]"), tmp, notify=notify)
    try:
        check(notify.wait_for("READY", 15), "no READY=1; stderr:\n" + d.stderr())
        check(read_input_registers(port, 0, 2)[0] == 0x5350, "magic")
        held = socket.create_connection(("127.0.0.1", port), timeout=2)
        held.sendall(struct.pack(">HHHBBHH", 1, 0, 6, 1, 4, 0, 2))
        check(len(held.recv(64)) >= 9, "no reply on the held connection")
        with open(d.config, "w") as f:
            # and a capture file: opened at start, so it too waits for a restart
            f.write(cfg("[10.0.0.0/8]", p=port + 1).replace("output:\n", f"output:\n  registration_capture: {tmp}/capture\n", 1))
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: "access lists reloaded" in d.stderr(), 5, "the access lists to be applied", d)
        err = d.stderr()
        check(re.search(r"reload: modbus[,\s][^\n]*needs a restart", err),
              "the port change is not named as needing a restart:\n" + err)
        check(re.search(r"reload: [^\n]*output\.registration_capture[^\n]*needs a restart", err),
              "the capture path change is not named as needing a restart:\n" + err)
        check(not os.path.exists(os.path.join(tmp, "capture")), "the capture folder was set up on reload")
        held.settimeout(2)
        try:
            closed = held.recv(64) == b""
        except ConnectionResetError:
            closed = True
        check(closed, "the open connection from a now refused client was not closed")
        held.close()
        refused = False
        try:
            read_input_registers(port, 0, 2)
        except (Failure, ConnectionError, OSError):
            refused = True
        check(refused, "a new connection from a refused client was served")
        with open(d.config, "w") as f:
            f.write(cfg("[127.0.0.0/8]"))
        d.proc.send_signal(signal.SIGHUP)
        wait_until(lambda: d.stderr().count("access lists reloaded") >= 2, 5, "the second reload", d)
        time.sleep(0.3)
        check(read_input_registers(port, 0, 2)[0] == 0x5350, "not served again after allowing 127.0.0.0/8")
        rc, _ = d.stop()
        check(rc == 0, f"rc {rc}")
    finally:
        d.kill()
        notify.close()


def case_modbus_connect_log_limited(a, tmp):
    """A PLC that connects for every poll: 30 connections in a few seconds are
    all served, but the journal gets at most 5 'connected' lines per 10 s."""
    port = free_port()
    cfg = sim_config() + f"modbus:\n  enabled: true\n  listen: 127.0.0.1\n  port: {port}\n"
    notify = NotifySocket(os.path.join(tmp, "notify.sock"))
    d = Daemon(a.sphered, cfg, tmp, notify=notify)
    try:
        check(notify.wait_for("READY", 15), "no READY=1; stderr:\n" + d.stderr())
        t0 = time.monotonic()
        for _ in range(30):
            check(read_input_registers(port, 0, 2)[0] == 0x5350, "magic")
        took = time.monotonic() - t0
        time.sleep(0.3)
        err = d.stderr()
        connected = [l for l in err.splitlines() if "modbus: client" in l and "connected" in l]
        check(took < 9, f"30 reads took {took:.1f} s: the window assumption does not hold")
        check(1 <= len(connected) <= 5, f"{len(connected)} 'connected' lines for 30 connections in {took:.1f} s")
        rc, _ = d.stop()
        check(rc == 0, f"rc {rc}")
    finally:
        d.kill()
        notify.close()


def parse_md_tables(md):
    """Rows of the input and holding register tables of docs/modbus.md."""
    tables, cur = {}, None
    for line in md.splitlines():
        if line.startswith("### Input registers"):
            cur = "input"
        elif line.startswith("### Holding registers"):
            cur = "holding"
        elif line.startswith("### Status bits"):
            cur = "status_bits"
        elif line.startswith("### Error codes"):
            cur = "error_codes"
        elif line.startswith("### ") or line.startswith("## "):
            cur = None
        elif (cur and line.startswith("| ") and not line.startswith("| PDU") and not line.startswith("| bit |")
              and not line.startswith("| code |") and not line.startswith("|---")):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            tables.setdefault(cur, []).append(cells)
    return tables


def case_register_map_export(a, tmp):
    """--register-map json / csv carry exactly the register table of docs/modbus.md."""
    rj = subprocess.run([a.sphered, "--register-map", "json"], capture_output=True, text=True, timeout=10)
    check(rj.returncode == 0, f"rc {rj.returncode}: {rj.stderr}")
    j = json.loads(rj.stdout)
    rc = subprocess.run([a.sphered, "--register-map", "csv"], capture_output=True, text=True, timeout=10)
    check(rc.returncode == 0, f"rc {rc.returncode}: {rc.stderr}")
    rows = list(csv.DictReader(io.StringIO(rc.stdout)))
    with open(os.path.join(a.source_dir, "docs", "modbus.md")) as f:
        md = parse_md_tables(f.read())
    for area, key, base in (("input", "input_registers", 30000), ("holding", "holding_registers", 40000)):
        check(len(md.get(area, [])) == len(j[key]), f"{area}: {len(md.get(area, []))} rows in docs, {len(j[key])} in json")
        for cells, e in zip(md[area], j[key]):
            first, count = e["first"], e["count"]
            addr = str(first) if count == 1 else f"{first}–{first + count - 1}"
            name = str(base + first + 1) if count == 1 else f"{base + first + 1}–{base + first + count}"
            check(cells == [addr, name, e["type"], e["content"]], f"docs row {cells} != json {e}")
    # The CSV is the JSON's tags, and the tags tile both register blocks.
    check(len(rows) == len(j["tags"]), "csv and json tag counts differ")
    for r, t in zip(rows, j["tags"]):
        check(r["tag"] == t["tag"] and int(r["address"]) == t["address"] and r["type"] == t["type"], f"{r} != {t}")
    nxt = 0
    for t in j["tags"]:
        if t["area"] != "input":
            continue
        check(t["address"] == nxt, f"input tags leave a gap or overlap at {nxt}: {t}")
        check(t["modicon"] == 30001 + t["address"], f"modicon name {t}")
        nxt = t["address"] + t["count"]
    last = md["input"][-1][0].split("–")[-1]  # the docs' last input row, e.g. "120–121"
    check(nxt == int(last) + 1, f"input tags end at {nxt}, the docs' input block at {int(last) + 1}")
    names = [t["tag"] for t in j["tags"]]
    check(len(names) == len(set(names)), "duplicate tag names")
    check("sphere7_z_mm" in names and "distance0_mm" in names and "error_plc_watchdog" in names, "expected tags missing")
    # As many status bits and error codes as docs/modbus.md lists (bits get appended: 12, 13 by issue #15).
    check(len(j["status_bits"]) == len(md["status_bits"]) and len(j["error_codes"]) == len(md["error_codes"]),
          f"bit / error tables: json {len(j['status_bits'])} / {len(j['error_codes'])}, "
          f"docs {len(md['status_bits'])} / {len(md['error_codes'])}")
    bad = subprocess.run([a.sphered, "--register-map", "xml"], capture_output=True, text=True, timeout=10)
    check(bad.returncode == 2 and "csv or json" in bad.stderr, f"bad format: rc {bad.returncode} {bad.stderr}")


CASES = {name[5:]: fn for name, fn in globals().items() if name.startswith("case_")}

if __name__ == "__main__":
    sys.exit(run_cases(CASES, "sphered-op-"))
