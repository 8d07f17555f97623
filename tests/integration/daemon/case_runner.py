"""What the black-box scripts beside it share: a failing check, and running one
named case in a scratch directory with the pass / fail exit code ctest reads
(0 pass, 1 fail; a case may exit 77 itself to be reported as skipped)."""
import argparse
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
