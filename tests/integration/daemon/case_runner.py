"""What the black-box scripts beside it share: a failing check, and running one
named case in a scratch directory with the pass / fail exit code ctest reads
(0 pass, 1 fail; a case may exit 77 itself to be reported as skipped)."""
import argparse
import json
import os
import socket
import struct
import sys
import tempfile


class Failure(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise Failure(msg)


def run_cases(cases, tmp_prefix, extra_args=()):
    """Parses --sphered, --source-dir, the options in extra_args and the case name,
    then runs cases[name](args, tmp_dir). Returns the exit code."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--sphered", required=True)
    ap.add_argument("--source-dir", required=True)
    for opt in extra_args:
        ap.add_argument(opt, required=True)
    ap.add_argument("case", choices=sorted(cases))
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix=tmp_prefix) as tmp:
        try:
            cases[a.case](a, tmp)
        except Failure as e:
            print(f"FAIL {a.case}: {e}", file=sys.stderr)
            return 1
    print(f"PASS {a.case}")
    return 0


def free_port():
    """A TCP port on 127.0.0.1 that nothing listens on (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_input_registers(port, address, count):
    """One raw Modbus TCP FC04 request (MBAP framing by hand: no client library needed)."""
    with socket.create_connection(("127.0.0.1", port), timeout=2) as c:
        c.sendall(struct.pack(">HHHBBHH", 1, 0, 6, 1, 4, address, count))
        data = b""
        while len(data) < 9 + 2 * count:
            chunk = c.recv(1024)
            check(chunk, "Modbus connection closed early")
            data += chunk
    _, _, _, _, fc, nbytes = struct.unpack(">HHHBBB", data[:9])
    check(fc == 4 and nbytes == 2 * count, f"Modbus reply fc={fc} bytes={nbytes}")
    return list(struct.unpack(f">{count}H", data[9:9 + 2 * count]))


def load_schema(a):
    """The JSON Lines schema (docs/jsonl.schema.json) as a validator; exits 77
    (skipped) without python3-jsonschema."""
    try:
        import jsonschema
    except ImportError:
        print("python3-jsonschema is not installed", file=sys.stderr)
        sys.exit(77)
    with open(os.path.join(a.source_dir, "docs", "jsonl.schema.json")) as f:
        schema = json.load(f)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)
