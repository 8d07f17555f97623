#!/usr/bin/python3
"""Black-box tests of the status page (src/http/) on the real daemon.

Each case starts sphered on the sim backend with http enabled on a free
loopback port and talks to it with curl (and headless Chromium): every
endpoint and its content type, the allow-list, refused methods and paths,
hostile clients while the daemon keeps measuring, and output.save_frames whose
folder replays to the same results.

    test_http.py --sphered PATH --source-dir DIR CASE
Exit 0 = pass, 1 = fail, 77 = skipped.
"""
import glob
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "daemon"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from case_runner import Failure, check, free_port, run_cases  # noqa: E402
import prom_text  # noqa: E402

CONFIG = """
calibration:
  camera_matrix: [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]]
  dist_coeffs: [-0.05, 0.01, 0, 0, 0]
  image_size: [640, 480]
sphere:
  radius_mm: 10
camera:
  backend: sim
  fps: {fps}
  frame_timeout_ms: 1000
  sim:
    supersample: 4
    noise_sigma: 1
    seed: 7
    spheres:
      - center_mm: [-30, -5, 250]
      - center_mm: [25, 10, 260]
    motion: {{kind: circular, radius_mm: 8, period_s: 4}}
output:
  stats_interval_s: 1
{output}
http:
  enabled: true
  port: {port}
{http}
{extra}
"""



def input_count(sphered):
    """The number of input registers, from the binary's own map (sphered --register-map json): blocks get appended."""
    r = subprocess.run([sphered, "--register-map", "json"], capture_output=True, text=True, timeout=20)
    check(r.returncode == 0, f"--register-map json: exit {r.returncode}: {r.stderr}")
    return max(b["first"] + b["count"] for b in json.loads(r.stdout)["input_registers"])



class Daemon:
    def __init__(self, a, tmp, fps=10, http="", output="", extra=""):
        self.port = free_port()
        self.cfg = os.path.join(tmp, "sphered.yaml")
        with open(self.cfg, "w") as f:
            f.write(CONFIG.format(fps=fps, port=self.port, http=http, output=output, extra=extra))
        self.log = open(os.path.join(tmp, "stderr.log"), "w+")
        self.p = subprocess.Popen([a.sphered, "--config", self.cfg], stdout=subprocess.DEVNULL, stderr=self.log)
        self.base = f"http://127.0.0.1:{self.port}"
        end = time.monotonic() + 20
        while time.monotonic() < end:
            check(self.p.poll() is None, f"daemon exited early: {self.stderr()}")
            code, _, body = curl(self.base + "/status.json")
            if code == 200 and json.loads(body).get("result"):
                return
            time.sleep(0.2)
        raise Failure("no result on /status.json within 20 s: " + self.stderr())

    def stderr(self):
        self.log.flush()
        self.log.seek(0)
        return self.log.read()[-3000:]

    def status(self):
        code, _, body = curl(self.base + "/status.json")
        check(code == 200, f"/status.json: {code}")
        return json.loads(body)

    def stop(self):
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
            try:
                self.p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.p.kill()
                raise Failure("daemon did not stop within 15 s of SIGTERM")
        return self.p.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()


def curl(url, *extra, timeout=10):
    """(HTTP status, content type, body bytes); status 0 when curl could not connect."""
    r = subprocess.run(["curl", "-s", "-g", "--max-time", str(timeout), "-o", "-", "-w", "\n%{http_code} %{content_type}",
                        *extra, url], capture_output=True)
    out = r.stdout
    body, _, tail = out.rpartition(b"\n")
    code, _, ctype = tail.decode().partition(" ")
    return int(code or 0), ctype, body


def need(tool):
    if not shutil.which(tool):
        print(f"SKIP: {tool} not installed (tools/install-deps.sh)")
        sys.exit(77)


def fps_over(jsonl, seconds):
    """Results per second over `seconds`, from the lines output.jsonl gains (not
    through HTTP: the page may be unreachable while it is attacked)."""
    def lines():
        with open(jsonl, "rb") as f:
            return f.read().count(b"\n")
    n0, t0 = lines(), time.monotonic()
    time.sleep(seconds)
    return (lines() - n0) / (time.monotonic() - t0)


def case_endpoints(a, tmp):
    need("curl")
    with Daemon(a, tmp) as d:
        code, ctype, body = curl(d.base + "/")
        check(code == 200 and ctype.startswith("text/html"), f"/: {code} {ctype}")
        html = body.decode()
        for needle in ('id="frame"', 'id="spheres"', 'id="counters"', 'id="modbus"', 'id="errors"', "/status.json"):
            check(needle in html, f"/ lacks {needle}")
        check("http://" not in html and "https://" not in html and "<link" not in html,
              "the page references an external resource (it must work without internet)")

        s = d.status()
        check(s["schema"] == 1 and s["version"], "status.json: schema / version")
        r = s["result"]
        check(len(r["spheres"]) == 2, f"two spheres expected, got {r['spheres']}")
        for sp in r["spheres"]:
            check(sp["valid"] and abs(sp["z_mm"] - 255) < 20, f"sphere {sp}")
            # A valid sphere carries its 3D 1 sigma (issue #11): positive and far below the ball's size.
            check(isinstance(sp.get("sigma_mm"), (int, float)) and 0 < sp["sigma_mm"] < 1,
                  f"sigma_mm of a valid sphere: {sp.get('sigma_mm')}")
        check(s["counters"]["frames_measured"] > 0 and s["camera"]["ok"], f"counters/camera: {s['counters']} {s['camera']}")
        check(s["camera"]["description"].startswith("sim"), f"camera description: {s['camera']}")
        check(s["modbus"]["enabled"] is False, "modbus disabled in this config")
        check(s["config"]["camera.backend"] == "sim", f"config summary: {s['config']}")

        for q, annotated in (("?annotated=1", True), ("?annotated=0", False), ("", True)):
            code, ctype, body = curl(d.base + "/frame.jpg" + q)
            check(code == 200 and ctype == "image/jpeg" and body[:3] == b"\xff\xd8\xff", f"/frame.jpg{q}: {code} {ctype}")
            from PIL import Image
            import io
            im = Image.open(io.BytesIO(body))
            check(im.size == (960, 720), f"/frame.jpg{q}: size {im.size} (http.frame_width 960 keeps 4:3)")
            # The overlay is coloured; the raw frame is grey.
            px = im.convert("RGB").getdata()
            coloured = sum(1 for (r_, g, b) in px if max(r_, g, b) - min(r_, g, b) > 60)
            check((coloured > 500) == annotated, f"/frame.jpg{q}: {coloured} coloured pixels, annotated={annotated}")
        code, _, _ = curl(d.base + "/frame.jpg?annotated=yes")
        check(code == 400, f"/frame.jpg?annotated=yes: {code}, expected 400")

        code, ctype, body = curl(d.base + "/metrics")
        check(code == 200 and ctype.startswith("text/plain") and "version=0.0.4" in ctype, f"/metrics: {code} {ctype}")
        text = body.decode()
        validate_metrics(text)
        values = {}
        for line in text.splitlines():
            if line.startswith("#") or not line:
                continue
            name, _, v = line.rpartition(" ")
            values[name] = float(v)
        for k in ("sphered_frames_received_total", "sphered_frames_measured_total", "sphered_frames_dropped_total",
                  "sphered_frames_incomplete_total", "sphered_frames_corrupt_total", "sphered_camera_reconnects_total",
                  "sphered_processing_seconds_count", "sphered_latency_seconds_count", 'sphered_sphere_valid{id="0"}',
                  'sphered_sphere_valid{id="1"}', 'sphered_latency_seconds_bucket{le="+Inf"}'):
            check(k in values, f"/metrics lacks {k}")
        # Modbus off: its families are declared, with no series.
        for fam in ("sphered_modbus_requests_total", "sphered_modbus_exceptions_total"):
            check(f"# TYPE {fam} counter" in text and not any(k.startswith(fam) for k in values),
                  f"/metrics with Modbus disabled: {fam}")
        check(values["sphered_frames_measured_total"] > 0, "measured counter")
        check(values['sphered_sphere_valid{id="0"}'] == 1, "sphere 0 valid gauge")
        check(values['sphered_latency_seconds_bucket{le="+Inf"}'] == values["sphered_latency_seconds_count"], "histogram +Inf")
        check(any(k.startswith("sphered_camera_errors_total{") for k in values), "camera errors by kind")
        check(d.stop() == 0, "clean exit")


def case_allow_list(a, tmp):
    need("curl")
    # 127.0.0.2 is loopback too: a client connecting from it is outside the list.
    with Daemon(a, tmp, http="  listen: 0.0.0.0\n  allow: [127.0.0.1/32]") as d:
        code, _, _ = curl(d.base + "/metrics")
        check(code == 200, f"allowed client: {code}")
        code, _, body = curl(f"http://127.0.0.2:{d.port}/metrics", "--interface", "127.0.0.2")
        check(code == 403, f"client 127.0.0.2 outside http.allow: {code} {body[:80]}")
        code, _, _ = curl(f"http://127.0.0.2:{d.port}/", "--interface", "127.0.0.2")
        check(code == 403, f"/ from outside the list: {code}")
        s = d.status()
        check(s["http"]["refused"] >= 2, f"refused counter {s['http']}")
    # The default binds loopback only.
    tmp2 = os.path.join(tmp, "default")
    os.makedirs(tmp2)
    with Daemon(a, tmp2) as d:
        out = subprocess.run(["ss", "-ltnH", f"sport = :{d.port}"], capture_output=True, text=True).stdout
        local = [line.split()[3] for line in out.splitlines() if line.strip()]
        check(local and all(x.startswith("127.0.0.1:") for x in local), f"default listen: {out}")


def case_refused_methods_and_paths(a, tmp):
    need("curl")
    with Daemon(a, tmp) as d:
        for path in ("/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/etc/passwd", "/status.json/../../../etc/passwd",
                     "/frame.jpg/..%2f..%2fetc%2fpasswd", "//etc/passwd", "/index.html"):
            code, _, body = curl(d.base + path, "--path-as-is")
            check(code in (400, 404), f"{path}: {code}")
            check(b"root:" not in body, f"{path} served a file")
        for method in ("POST", "PUT", "DELETE", "PATCH"):
            code, _, _ = curl(d.base + "/status.json", "-X", method, "-d", "x=1")
            check(code in (405, 413), f"{method}: {code} (no write endpoints)")
        code, _, _ = curl(d.base + "/", "-H", "X-Big: " + "a" * 20000)
        check(code in (400, 431, 0), f"20 kB header: {code}")
        code, _, _ = curl(d.base + "/status.json")
        check(code == 200, "still serving")


def chromium():
    for c in ("chromium", "chromium-browser"):
        if shutil.which(c):
            return c
    print("SKIP: chromium not installed (tools/install-deps.sh)")
    sys.exit(77)


CHROME_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--hide-scrollbars", "--window-size=1400,1000", "--virtual-time-budget=6000"]


def case_browser(a, tmp):
    exe = chromium()
    from PIL import Image
    with Daemon(a, tmp) as d:
        time.sleep(1)
        prof = os.path.join(tmp, "profile")
        dom = subprocess.run([exe, *CHROME_FLAGS, f"--user-data-dir={prof}", "--dump-dom", d.base + "/"],
                             capture_output=True, text=True, timeout=120).stdout
        check('id="spheres"' in dom, "no DOM dumped: " + dom[:300])
        tbody = dom.split('id="spheres">', 1)[1].split("</tbody>", 1)[0]
        check(tbody.count("<tr") == 2 and tbody.count(">valid<") == 2, f"sphere table not filled by the script: {tbody[:400]}")
        check("frames received" in dom and "waiting for /status.json" not in dom, "counters not rendered")
        png = os.path.join(tmp, "page.png")
        prof2 = os.path.join(tmp, "profile2")
        subprocess.run([exe, *CHROME_FLAGS, f"--user-data-dir={prof2}", f"--screenshot={png}", d.base + "/"],
                       capture_output=True, timeout=120)
        check(os.path.exists(png), "no screenshot")
        im = Image.open(png).convert("RGB")
        # The frame occupies the left column: it must not be blank (background
        # only) and must show the overlay's colours.
        w, h = im.size
        region = im.crop((10, 60, int(w * 0.58), int(h * 0.75)))
        colours = region.getcolors(1 << 20) or []
        check(len(colours) > 200, f"screenshot frame area nearly blank: {len(colours)} colours")
        px = region.getdata()
        bright = sum(1 for p in px if sum(p) > 300)
        check(bright > 2000, f"screenshot shows no image content ({bright} bright pixels)")
        out = os.environ.get("SPHERED_SCREENSHOT_OUT")
        if out:
            shutil.copy(png, out)


def case_hostile_clients(a, tmp):
    need("curl")
    jsonl = os.path.join(tmp, "live.jsonl")
    with Daemon(a, tmp, fps=10, output=f"  jsonl: {jsonl}") as d:
        base_fps = fps_over(jsonl, 3)
        check(base_fps > 8, f"baseline {base_fps:.1f} fps")
        stop = threading.Event()
        socks = []
        errors = []

        def slowloris():
            # 40 connections, each sending one header byte every 0.5 s.
            mine = []
            for _ in range(40):
                try:
                    s = socket.create_connection(("127.0.0.1", d.port), timeout=2)
                    s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")
                    mine.append(s)
                except OSError as e:
                    errors.append(str(e))
            while not stop.is_set():
                for s in mine:
                    try:
                        s.send(b"X")
                    except OSError:
                        pass
                time.sleep(0.5)
            for s in mine:
                s.close()

        def flood():
            # 500 connections opened and held without a byte, then dropped.
            while not stop.is_set():
                held = []
                for _ in range(500):
                    try:
                        held.append(socket.create_connection(("127.0.0.1", d.port), timeout=2))
                    except OSError:
                        break
                socks.append(len(held))
                time.sleep(1)
                for s in held:
                    s.close()

        def garbage():
            while not stop.is_set():
                for payload in (b"GET /" + b"A" * 100000 + b" HTTP/1.1\r\n\r\n",
                                b"GET / HTTP/1.1\r\n" + b"X-A: " + b"b" * 65536 + b"\r\n\r\n",
                                b"GET /../../../../etc/passwd HTTP/1.1\r\nHost: x\r\n\r\n",
                                b"\x00\xff" * 5000):
                    try:
                        s = socket.create_connection(("127.0.0.1", d.port), timeout=2)
                        s.sendall(payload)
                        s.recv(100)
                        s.close()
                    except OSError:
                        pass

        threads = [threading.Thread(target=f) for f in (slowloris, flood, garbage)]
        for t in threads:
            t.start()
        time.sleep(1)
        try:
            attack_fps = fps_over(jsonl, 6)
        finally:
            stop.set()
            for t in threads:
                t.join()
        print(f"fps baseline {base_fps:.2f}, under attack {attack_fps:.2f}; flood rounds held {socks}")
        check(d.p.poll() is None, "daemon died under attack: " + d.stderr())
        check(attack_fps >= 0.9 * base_fps, f"frame rate fell under attack: {attack_fps:.2f} vs {base_fps:.2f}")
        check(max(socks or [0]) >= 100, f"the flood could not open connections: {socks}")
        # The server recovers once the attack ends (timeouts close what is left).
        end = time.monotonic() + 20
        code = 0
        while time.monotonic() < end:
            code, _, _ = curl(d.base + "/metrics", timeout=3)
            if code == 200:
                break
            time.sleep(0.5)
        check(code == 200, "server does not answer after the attack")
        check(d.stop() == 0, "clean exit after the attack")


def replay_lines(a, cfg, folder, tmp):
    out = os.path.join(tmp, "replay-" + os.path.basename(folder) + ".jsonl")
    r = subprocess.run([a.sphered, "--config", cfg, "--replay", folder, "--output", out], capture_output=True, text=True,
                       timeout=120)
    check(r.returncode == 0, f"replay failed: {r.stderr[-2000:]}")
    return [json.loads(l) for l in open(out)]


def case_save_frames_replay(a, tmp):
    need("curl")
    save_dir = os.path.join(tmp, "saved")
    out = f"""  save_frames:
    enabled: true
    dir: {save_dir}
    ring: 6
    max_sets: 2
    min_interval_s: 0
"""
    with Daemon(a, tmp, fps=10, output=out) as d:
        time.sleep(1.5)
        for i in range(3):  # three requests; max_sets keeps the newest two
            d.p.send_signal(signal.SIGUSR1)
            time.sleep(1.5)
        check(d.stop() == 0, "clean exit")
        log = d.stderr()
    sets = sorted(glob.glob(os.path.join(save_dir, "frames-*")))
    check(len(sets) == 2, f"max_sets 2: {sets}; log: {log[-800:]}")
    for s in sets:
        pngs = sorted(glob.glob(os.path.join(s, "*.png")))
        live = [json.loads(l) for l in open(os.path.join(s, "results.jsonl"))]
        check(len(pngs) == 6 and len(live) == 6, f"{s}: {len(pngs)} png, {len(live)} lines (ring 6)")
        replayed = replay_lines(a, d.cfg, s, tmp)
        check(len(replayed) == len(live), "line count")
        devs = []
        for lv, rp in zip(live, replayed):
            check(lv["status"] == rp["status"], f"status {lv['status']} vs {rp['status']}")
            check(len(lv["spheres"]) == len(rp["spheres"]), "sphere count")
            for x, y in zip(lv["spheres"], rp["spheres"]):
                check(x["valid"] == y["valid"], "validity")
                if x["valid"]:
                    dev = max(abs(x["position_mm"][k] - y["position_mm"][k]) for k in "xyz")
                    # Same pixels, same pipeline: the saved frames are lossless.
                    devs.append(dev)
        print(f"{os.path.basename(s)}: replay vs live, max position difference per frame (mm): "
              + " ".join(f"{v:.2g}" for v in devs))
        # Same lossless pixels and the same pipeline; the live pipeline carries
        # tracking state (ROIs, the edge width estimate) from frames before the
        # ring, the replay starts cold: the difference must stay far below the
        # measurement's own noise (~0.01 mm here), not bit-exact.
        check(max(devs) < 0.02, f"replayed positions differ by up to {max(devs)} mm")


def case_annotate_replay(a, tmp):
    # Frames rendered by the daemon's own save, then annotated by the replay.
    save_dir = os.path.join(tmp, "saved")
    out = f"""  save_frames:
    enabled: true
    dir: {save_dir}
    ring: 3
"""
    with Daemon(a, tmp, fps=10, output=out) as d:
        time.sleep(1)
        d.p.send_signal(signal.SIGUSR1)
        time.sleep(1.5)
        d.stop()
    s = sorted(glob.glob(os.path.join(save_dir, "frames-*")))[-1]
    ann = os.path.join(tmp, "annotated")
    r = subprocess.run([a.sphered, "--config", d.cfg, "--replay", s, "--annotate", ann, "--output", os.path.join(tmp, "o.jsonl")],
                       capture_output=True, text=True, timeout=120)
    check(r.returncode == 0, r.stderr[-1500:])
    from PIL import Image
    pngs = sorted(glob.glob(os.path.join(ann, "*.png")))
    check(len(pngs) == 3, f"one annotated PNG per frame: {pngs}")
    im = Image.open(pngs[0]).convert("RGB")
    check(im.size == (640, 480), f"full size: {im.size}")
    px = list(im.getdata())
    green = sum(1 for (r_, g, b) in px if g > 180 and r_ < 140 and b < 120)
    yellow = sum(1 for (r_, g, b) in px if r_ > 200 and g > 200 and b < 60)
    check(green > 200, f"no fitted ellipse drawn ({green} green px)")
    check(yellow > 100, f"no edge points drawn ({yellow} yellow px)")


def validate_metrics(text):
    """The whole /metrics text: the strict reader (prom_text.py) and Debian's
    prometheus_client parser must both accept it and read the same samples.
    Returns prom_text's families."""
    try:
        fams = prom_text.parse(text)
    except prom_text.FormatError as e:
        raise Failure(f"/metrics is not valid Prometheus text: {e}\n{text[:3000]}")
    try:
        from prometheus_client.parser import text_string_to_metric_families
    except ModuleNotFoundError:
        print("SKIP: python3-prometheus-client not installed (tools/install-deps.sh)")
        sys.exit(77)
    try:
        theirs = {(smp.name, tuple(sorted(smp.labels.items()))): smp.value
                  for fam in text_string_to_metric_families(text) for smp in fam.samples}
    except ValueError as e:
        raise Failure(f"prometheus_client refuses /metrics: {e}")
    mine = {k: v for f in fams.values() for k, v in f.samples.items()}
    same = mine.keys() == theirs.keys() and all(
        mine[k] == theirs[k] or (mine[k] != mine[k] and theirs[k] != theirs[k]) for k in mine)
    check(same, f"the two parsers read different samples: {set(mine.items()) ^ set(theirs.items())}")
    return fams


def modbus_series(fams):
    """{function: n} and {(function, exception): n} from the Modbus families."""
    req = {dict(lb)["function"]: v for (_, lb), v in fams["sphered_modbus_requests_total"].samples.items()}
    exc = {(dict(lb)["function"], dict(lb)["exception"]): v
           for (_, lb), v in fams["sphered_modbus_exceptions_total"].samples.items()}
    return req, exc


def pymodbus_client(port):
    try:
        from pymodbus.client import ModbusTcpClient
    except ModuleNotFoundError as e:  # Debian 12's pymodbus imports pyserial-asyncio even for TCP
        if e.name == "serial_asyncio":
            import types
            sys.modules["serial_asyncio"] = types.SimpleNamespace(create_serial_connection=None)
            from pymodbus.client import ModbusTcpClient
        elif e.name == "pymodbus":
            print("SKIP: python3-pymodbus not installed (tools/install-deps.sh)")
            sys.exit(77)
        else:
            raise
    c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    check(c.connect(), f"pymodbus cannot connect to port {port}")
    return c


def raw_modbus(port, frames):
    """Sends MBAP frames one at a time on one connection; returns each reply's
    bytes (b"" once the server has closed)."""
    replies = []
    with socket.create_connection(("127.0.0.1", port), timeout=3) as s:
        for f in frames:
            s.sendall(f)
            buf = b""
            while len(buf) < 6 or len(buf) < 6 + int.from_bytes(buf[4:6], "big"):
                chunk = s.recv(512)
                if not chunk:
                    break
                buf += chunk
            replies.append(buf)
    return replies


def mbap(tid, pdu, unit=1):
    return tid.to_bytes(2, "big") + b"\0\0" + (len(pdu) + 1).to_bytes(2, "big") + bytes([unit]) + bytes(pdu)


def case_modbus_metrics(a, tmp):
    """/metrics counts Modbus requests by function code and exceptions by
    function and exception code, exactly as real clients sent them."""
    need("curl")
    n_input = input_count(a.sphered)
    need("mbpoll")
    mport = free_port()
    modbus = f"modbus:\n  enabled: true\n  listen: 127.0.0.1\n  port: {mport}\n"
    with Daemon(a, tmp, extra=modbus) as d:
        def metrics():
            code, ctype, body = curl(d.base + "/metrics")
            check(code == 200 and "version=0.0.4" in ctype, f"/metrics: {code} {ctype}")
            return validate_metrics(body.decode())

        req, exc = modbus_series(metrics())
        check(req == {} and exc == {}, f"before any Modbus client: {req} {exc}")

        c = pymodbus_client(mport)
        want_req, want_exc = {}, {}

        def sent(fn, exc_code=None):
            want_req[fn] = want_req.get(fn, 0) + 1
            if exc_code:
                want_exc[(fn, exc_code)] = want_exc.get((fn, exc_code), 0) + 1

        def expect(r, exc_code, what):
            if exc_code is None:
                check(not r.isError(), f"pymodbus {what}: {r}")
            else:
                check(r.isError() and getattr(r, "exception_code", None) == exc_code,
                      f"pymodbus {what}: {r}, expected exception {exc_code}")

        # pymodbus: good reads and writes, then illegal ones.
        for _ in range(5):
            expect(c.read_input_registers(0, 122, slave=1), None, "FC04 block")
            sent("0x04")
        for _ in range(3):
            expect(c.read_holding_registers(1000, 10, slave=1), None, "FC03 mirror")
            sent("0x03")
        for v in (7, 8):  # holding register 3 is reserved: stored, no effect
            expect(c.write_register(3, v, slave=1), None, "FC06 register 3")
            sent("0x06")
        expect(c.write_registers(3, [1, 2], slave=1), None, "FC16 registers 3-4")
        sent("0x10")
        expect(c.read_input_registers(n_input - 4, 10, slave=1), 2, "FC04 past the last input register")
        sent("0x04", "0x02")
        expect(c.read_holding_registers(1000, 126, slave=1), 3, "FC03 of 126 registers")
        sent("0x03", "0x03")
        expect(c.write_register(26, 1, slave=1), 2, "FC06 to a register that is not writable")
        sent("0x06", "0x02")
        expect(c.write_register(0, 0x8000, slave=1), 3, "FC06 with a reserved control bit")
        sent("0x06", "0x03")
        for _ in range(2):
            expect(c.read_coils(0, 8, slave=1), 1, "FC01 (no coils)")
            sent("0x01", "0x01")
        expect(c.read_discrete_inputs(0, 8, slave=1), 1, "FC02 (no discrete inputs)")
        sent("0x02", "0x01")
        c.close()

        # mbpoll (libmodbus): one request per run.
        def mbpoll(*args, ok=True):
            r = subprocess.run(["mbpoll", "-m", "tcp", "-p", str(mport), "-a", "1", "-0", "-1", "-o", "2", *args],
                               capture_output=True, text=True, timeout=30)
            check((r.returncode == 0) == ok, f"mbpoll {args}: exit {r.returncode}: {r.stdout[-300:]} {r.stderr[-300:]}")
        mbpoll("-t", "3", "-r", "0", "-c", "10", "127.0.0.1")
        sent("0x04")
        mbpoll("-t", "4", "-r", "1000", "-c", "4", "127.0.0.1")
        sent("0x03")
        mbpoll("-t", "4", "-r", "3", "127.0.0.1", "9")
        sent("0x06")
        mbpoll("-t", "3", "-r", str(n_input - 1), "-c", "2", "127.0.0.1", ok=False)
        sent("0x04", "0x02")
        mbpoll("-t", "0", "-r", "0", "-c", "4", "127.0.0.1", ok=False)
        sent("0x01", "0x01")

        # Raw frames no client library sends: unknown function codes (one an
        # exception code sent as a request), report server id, then a PDU
        # longer than its function code allows, which closes the connection
        # unanswered and is no request.
        replies = raw_modbus(mport, [mbap(1, [0x41]), mbap(2, [0x83, 0, 0, 0, 1]), mbap(3, [0x11]),
                                     mbap(4, [0x04, 0, 0, 0, 1, 0xFF])])
        check(replies[0][7:9] == b"\xc1\x01" and replies[1][7:9] == b"\x83\x01", f"unknown functions: {replies[:2]}")
        check(replies[2][7:8] == b"\x11" and replies[3] == b"", f"report server id / smuggled frame: {replies[2:]}")
        sent("0x41", "0x01")
        sent("0x83", "0x01")
        sent("0x11")

        req, exc = modbus_series(metrics())
        want_req_f = {k: float(v) for k, v in want_req.items()}
        want_exc_f = {k: float(v) for k, v in want_exc.items()}
        check(req == want_req_f, f"requests by function: /metrics {req}, sent {want_req_f}")
        check(exc == want_exc_f, f"exceptions by function: /metrics {exc}, sent {want_exc_f}")
        s = d.status()["modbus"]
        check(s["requests"] == sum(want_req.values()) and s["exceptions"] == sum(want_exc.values()),
              f"status.json totals {s['requests']} / {s['exceptions']}")
        check(s["requests_by_function"] == want_req, f"status.json by function: {s['requests_by_function']}")
        nested = {}
        for (fn, ex), n in want_exc.items():
            nested.setdefault(fn, {})[ex] = n
        check(s["exceptions_by_function"] == nested, f"status.json exceptions: {s['exceptions_by_function']}")
        check(isinstance(s["last_request_unix_ms"], int) and abs(s["last_request_unix_ms"] / 1000 - time.time()) < 60,
              f"last_request_unix_ms: {s['last_request_unix_ms']}")
        code, _, html = curl(d.base + "/")
        check(code == 200 and b"requests by function" in html, "the page does not show the counts by function")
        print(f"sent and counted: requests {want_req}, exceptions {want_exc}")
        check(d.stop() == 0, "clean exit")


def case_prometheus_parser_self_test(a, tmp):
    """The strict reader refuses broken texts (else the checks above prove nothing)."""
    try:
        prom_text.self_test()
    except AssertionError as e:
        raise Failure(str(e))


CASES = {
    "endpoints": case_endpoints,
    "allow_list": case_allow_list,
    "refused_methods_and_paths": case_refused_methods_and_paths,
    "browser": case_browser,
    "hostile_clients": case_hostile_clients,
    "save_frames_replay": case_save_frames_replay,
    "annotate_replay": case_annotate_replay,
    "modbus_metrics": case_modbus_metrics,
    "prometheus_parser_self_test": case_prometheus_parser_self_test,
}

if __name__ == "__main__":
    sys.exit(run_cases(CASES, "sphered-http-"))
