#!/usr/bin/python3
"""HTTP load for perf.sh: N clients polling the status page like a browser.

    poll_http.py --port P --clients N --seconds S [--rate HZ]

Each client is a thread with its own keep-alive connection (as the page's
script in a browser has) and fetches /, /status.json, /frame.jpg?annotated=1
and /metrics, one after the other, HZ rounds a second (default 4), for S
seconds from the first frame the server shows; it reconnects after an error. At the end it prints one line of
figures per path (answers 200 per second, other answers by status, response
time p50 / p99 / max in ms).
Load only: it never fails, whatever the server answers.
"""
import argparse
import http.client
import threading
import time

PATHS = ["/", "/status.json", "/frame.jpg?annotated=1", "/metrics"]


def client(port, rate, end, times, errors, lock):
    conn = None
    period = 1.0 / rate
    nxt = time.monotonic()
    while time.monotonic() < end:
        for path in PATHS:
            t0 = time.monotonic()
            try:
                if conn is None:
                    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
                conn.request("GET", path)
                r = conn.getresponse()
                r.read()
                status = r.status
            except (OSError, http.client.HTTPException):
                status = "no answer"
                if conn is not None:
                    conn.close()
                conn = None
            dt = (time.monotonic() - t0) * 1000
            with lock:
                if status == 200:
                    times[path].append(dt)
                else:  # e.g. 503 from /frame.jpg before the first result
                    errors[path][status] = errors[path].get(status, 0) + 1
        nxt += period
        time.sleep(max(0.0, nxt - time.monotonic()))
    if conn is not None:
        conn.close()


def pct(v, q):
    return sorted(v)[min(len(v) - 1, int(q * len(v)))] if v else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--clients", type=int, required=True)
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--rate", type=float, default=4.0)
    a = ap.parse_args()
    times = {p: [] for p in PATHS}
    errors = {p: {} for p in PATHS}
    lock = threading.Lock()
    # The clock starts once the daemon serves a frame (its start-up, 503
    # before the first result, is not the load being measured); 20 s at most.
    give_up = time.monotonic() + 20
    while time.monotonic() < give_up:
        try:
            c = http.client.HTTPConnection("127.0.0.1", a.port, timeout=2)
            c.request("GET", "/frame.jpg?annotated=1")
            ready = c.getresponse().status == 200
            c.close()
            if ready:
                break
        except (OSError, http.client.HTTPException):
            pass
        time.sleep(0.1)
    end = time.monotonic() + a.seconds
    threads = [threading.Thread(target=client, args=(a.port, a.rate, end, times, errors, lock), daemon=True)
               for _ in range(a.clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    parts = []
    for p in PATHS:
        v = times[p]
        other = ",".join(f"{k}x{n}" for k, n in errors[p].items()) if errors[p] else "0"
        parts.append(f"{p} {len(v) / a.seconds:.1f}/s non-200 {other} ms p50 {pct(v, 0.5):.1f} p99 {pct(v, 0.99):.1f} "
                     f"max {max(v) if v else float('nan'):.1f}")
    print("; ".join(parts))


if __name__ == "__main__":
    main()
