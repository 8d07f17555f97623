#!/usr/bin/python3
"""The man pages in man/ and the programs' --help.

  warnings   man --warnings -l on every page: no output on stderr at all.
  options    every option `sphered --help` and `sphered-calibrate --help` name
             is documented in sphered(1) / sphered-calibrate(1); sphered --help
             names its exit codes, signals and files.
  keys       every key of the shipped configurations (config/*.yaml) is
             documented in sphered.yaml(5).

    test_manpages.py --sphered PATH --calibrate PATH --source-dir DIR CASE
Exit 0 = pass, 1 = fail, 77 = skipped (man-db missing).
"""
import argparse
import os
import re
import shutil
import subprocess
import sys

PAGES = ("sphered.1", "sphered-calibrate.1", "sphered.yaml.5")


class Failure(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise Failure(msg)


def render(a, page):
    """The page as plain text (what `man` shows, without bold/underline), and groff's warnings."""
    if not shutil.which("man"):
        print("SKIP: man (man-db) not installed")
        sys.exit(77)
    env = dict(os.environ, LC_ALL="C.UTF-8", MANWIDTH="80", MAN_KEEP_FORMATTING="", MANPAGER="cat", PAGER="cat")
    r = subprocess.run(["man", "--warnings", "-E", "UTF-8", "-l", "-Tutf8", os.path.join(a.source_dir, "man", page)],
                       capture_output=True, text=True, env=env, timeout=60)
    check(r.returncode == 0, f"man -l {page}: exit {r.returncode}: {r.stderr}")
    text = re.sub(r".\x08", "", r.stdout)        # overstrike bold / underline
    text = text.replace("\u2010", "-").replace("\u2212", "-")
    return text, r.stderr


def case_warnings(a):
    for page in PAGES:
        text, err = render(a, page)
        check(err.strip() == "", f"man --warnings {page}:\n{err}")
        check(len(text) > 1000, f"{page} renders to {len(text)} characters")


def help_options(prog):
    r = subprocess.run([prog, "--help"], capture_output=True, text=True, timeout=30)
    check(r.returncode == 0, f"{prog} --help: exit {r.returncode}")
    opts = set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*|-[a-zA-Z])(?![\w-])", r.stdout))
    return r.stdout, opts


def case_options(a):
    for prog, page in ((a.sphered, "sphered.1"), (a.calibrate, "sphered-calibrate.1")):
        out, opts = help_options(prog)
        check(len(opts) >= 5, f"{prog} --help names only {sorted(opts)}")
        text, _ = render(a, page)
        undocumented = sorted(o for o in opts if not re.search(rf"(?<![\w-]){re.escape(o)}(?![\w-])", text))
        check(not undocumented, f"{page} does not document {undocumented}")
    out, _ = help_options(a.sphered)
    for want in ("exit codes:", "signals:", "files:", "SIGTERM", "/etc/sphered/sphered.yaml",
                 "/etc/sphered/calibration.yaml", "sphered.yaml(5)"):
        check(want in out, f"sphered --help does not mention {want!r}")
    text, _ = render(a, "sphered.1")
    for section in ("EXIT STATUS", "SIGNALS", "FILES", "ENVIRONMENT", "SEE ALSO"):
        check(re.search(rf"^{section}$", text, re.M), f"sphered(1) has no {section} section")


def config_keys(node, prefix=""):
    if isinstance(node, dict):
        for k, v in node.items():
            key = f"{prefix}{k}"
            yield key
            yield from config_keys(v, key + ".")
    elif isinstance(node, list):
        for item in node:
            yield from config_keys(item, prefix)


def case_keys(a):
    import yaml  # python3-yaml
    text, _ = render(a, "sphered.yaml.5")
    text = re.sub(r"\s+", " ", text)
    missing = []
    for name in ("sphered.yaml", "sphered-sim.yaml"):
        with open(os.path.join(a.source_dir, "config", name)) as f:
            doc = yaml.safe_load(f)
        for key in sorted(set(config_keys(doc))):
            # camera.sim.* is documented as a list of its keys (the leaf names).
            probe = key.rsplit(".", 1)[-1] if key.startswith("camera.sim.") else key
            if not re.search(rf"(?<![\w.]){re.escape(probe)}(?![\w])", text):
                missing.append(f"{name}: {key}")
    check(not missing, "keys not documented in sphered.yaml(5):\n  " + "\n  ".join(missing))


CASES = {"warnings": case_warnings, "options": case_options, "keys": case_keys}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sphered", required=True)
    ap.add_argument("--calibrate", required=True)
    ap.add_argument("--source-dir", required=True)
    ap.add_argument("case", choices=sorted(CASES))
    a = ap.parse_args()
    try:
        CASES[a.case](a)
    except Failure as e:
        print(f"FAIL {a.case}: {e}", file=sys.stderr)
        return 1
    print(f"PASS {a.case}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
