#!/usr/bin/python3
"""The Debian package (cmake/Package.cmake, docs/packaging.md), built from the
test's build tree and checked the way a Debian user would meet it.

  build     cpack -G DEB twice into WORK: sphered_<v>-<rev>_<arch>.deb (+ -dbgsym
            .ddeb) and the same tree with a higher Debian revision (the upgrade).
  lintian   lintian --fail-on error; every warning must be one docs/packaging.md
            lists as kept, with its reason.
  layout    dpkg-deb -c / -I / -x: paths, ownership, conffiles, stripped ELF
            files with their debug symbols in the .ddeb, Depends generated from
            the binaries' NEEDED libraries, maintainer scripts that enable nothing.
  install   (root only) dpkg -i on this machine: user, folders, service files,
            nothing enabled, the installed daemon measures the shipped simulator
            config; the config edited and a calibration added; the same
            package again and the newer one: the edit survives; dpkg -r keeps
            the conffile, calibration and state; dpkg -P removes them.

    test_package.py --build-dir DIR --source-dir DIR --work DIR CASE
Exit 0 = pass, 1 = fail, 77 = skipped (with the reason on stdout).
"""
import argparse
import glob
import grp
import os
import pwd
import re
import shutil
import subprocess
import sys
import tempfile

UPGRADE_RELEASE = "900"   # the "newer" package: same tree, Debian revision 900


class Failure(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise Failure(msg)


def skip(why):
    print(f"SKIP: {why}")
    sys.exit(77)


def run(cmd, timeout=300, ok=True, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL, **kw)
    if ok:
        check(r.returncode == 0, f"{' '.join(cmd)}: exit {r.returncode}\n{r.stdout}\n{r.stderr}")
    return r


def need(*tools):
    for t in tools:
        if not shutil.which(t):
            skip(f"{t} not installed (tools/install-deps.sh installs it)")


def arch():
    return run(["dpkg", "--print-architecture"]).stdout.strip()


def cache_value(build_dir, name):
    with open(os.path.join(build_dir, "CMakeCache.txt")) as f:
        m = re.search(rf"^{name}:[A-Z]+=(.*)$", f.read(), re.M)
    return m.group(1) if m else None


def version(a):
    with open(os.path.join(a.build_dir, "CPackConfig.cmake")) as f:
        m = re.search(r'^set\(CPACK_PACKAGE_VERSION "([^"]+)"\)', f.read(), re.M)
    check(m is not None, "no CPACK_PACKAGE_VERSION in CPackConfig.cmake")
    return m.group(1)


def debs(a):
    """The two packages 'build' made: (first, upgrade)."""
    v, rel, ar = version(a), cache_value(a.build_dir, "SPHERED_DEB_RELEASE"), arch()
    first = os.path.join(a.work, "v1", f"sphered_{v}-{rel}_{ar}.deb")
    second = os.path.join(a.work, "v2", f"sphered_{v}-{UPGRADE_RELEASE}_{ar}.deb")
    for p in (first, second):
        check(os.path.isfile(p), f"{p} missing: run the package.build test first")
    return first, second


# --- build -------------------------------------------------------------------

def cpack(a, out, *defs):
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    cmd = ["cpack", "-G", "DEB", "--config", os.path.join(a.build_dir, "CPackConfig.cmake"), "-B", out]
    for d in defs:
        cmd += ["-D", d]
    r = run(cmd, timeout=900)
    print(r.stdout.strip())
    shutil.rmtree(os.path.join(out, "_CPack_Packages"), ignore_errors=True)   # the staging tree: not needed


def case_build(a, tmp):
    need("cpack", "dpkg-deb", "dpkg-shlibdeps", "file", "objcopy")
    first_expect = os.path.join(a.work, "v1", f"sphered_{version(a)}-{cache_value(a.build_dir, 'SPHERED_DEB_RELEASE')}_{arch()}.deb")
    cpack(a, os.path.join(a.work, "v1"))
    check(os.path.isfile(first_expect), f"cpack did not make {first_expect}: {os.listdir(os.path.dirname(first_expect))}")
    ddebs = glob.glob(os.path.join(a.work, "v1", "sphered-dbgsym_*.ddeb"))
    check(len(ddebs) == 1, f"no sphered-dbgsym .ddeb beside it: {os.listdir(os.path.join(a.work, 'v1'))}")
    # The upgrade: the same tree as a newer Debian revision (no debug package: not needed, saves time;
    # then CPack must strip, see cmake/Package.cmake).
    cpack(a, os.path.join(a.work, "v2"), f"CPACK_DEBIAN_PACKAGE_RELEASE={UPGRADE_RELEASE}",
          "CPACK_DEBIAN_DEBUGINFO_PACKAGE=OFF", "CPACK_STRIP_FILES=ON")
    first, second = debs(a)
    r = run(["dpkg", "--compare-versions", pkg_field(second, "Version"), "gt", pkg_field(first, "Version")], ok=False)
    check(r.returncode == 0, "the upgrade package's version is not higher")
    for p in (first, second, ddebs[0]):
        print(f"{os.path.basename(p)}: {os.path.getsize(p) / 1e6:.1f} MB")


def pkg_field(deb, field):
    return run(["dpkg-deb", "-f", deb, field]).stdout.strip()


# --- lintian -----------------------------------------------------------------

def kept_warnings(a):
    """Tags docs/packaging.md lists under its 'Lintian' section as `tag-name`."""
    with open(os.path.join(a.source_dir, "docs", "packaging.md")) as f:
        text = f.read()
    m = re.search(r"^## Lintian.*?(?=^## |\Z)", text, re.M | re.S)
    check(m is not None, "docs/packaging.md has no '## Lintian' section")
    return set(re.findall(r"^\s*[-|]\s*`([a-z0-9][a-z0-9+.-]+)`", m.group(0), re.M))


def case_lintian(a, tmp):
    need("lintian")
    first, _ = debs(a)
    r = run(["lintian", "--fail-on", "error", "--display-level", ">=info", "--tag-display-limit", "0", first],
            ok=False, timeout=600)
    out = (r.stdout + r.stderr).strip()
    print(out or "(lintian printed nothing)")
    check(r.returncode == 0, f"lintian found errors (exit {r.returncode})")
    tags = re.findall(r"^([EWIPX]): sphered[^:]*: ([a-z0-9][a-z0-9+.-]+)", out, re.M)
    check(not [t for s, t in tags if s == "E"], "lintian errors")
    kept = kept_warnings(a)
    unlisted = sorted({t for s, t in tags if s == "W" and t not in kept})
    check(not unlisted, f"lintian warnings not listed (with a reason) in docs/packaging.md: {unlisted}")


# --- layout ------------------------------------------------------------------

EXPECTED = [
    "./usr/bin/sphered",
    "./usr/bin/sphered-calibrate",
    "./etc/sphered/sphered.yaml",
    "./usr/share/sphered/sphered-sim.yaml",
    "./usr/lib/systemd/system/sphered.service",
    "./usr/lib/sysusers.d/sphered.conf",
    "./usr/lib/tmpfiles.d/sphered.conf",
    "./usr/lib/sysctl.d/60-sphered.conf",
    "./usr/lib/udev/rules.d/70-sphered-u3v.rules",
    "./usr/share/man/man1/sphered.1.gz",
    "./usr/share/man/man1/sphered-calibrate.1.gz",
    "./usr/share/man/man5/sphered.yaml.5.gz",
    "./usr/share/doc/sphered/copyright",
    "./usr/share/doc/sphered/changelog.Debian.gz",
    "./usr/share/doc/sphered/README.md",
    "./usr/share/doc/sphered/docs/bring-up.md",
    "./usr/share/doc/sphered/docs/packaging.md",
]


def elf_files(root):
    out = []
    for dirpath, _, files in os.walk(root):
        for f in files:
            p = os.path.join(dirpath, f)
            if not os.path.islink(p):
                with open(p, "rb") as fh:
                    if fh.read(4) == b"\x7fELF":
                        out.append(p)
    return out


def build_id(path):
    r = run(["readelf", "-n", path])
    m = re.search(r"Build ID: ([0-9a-f]+)", r.stdout)
    check(m is not None, f"{path}: no build id")
    return m.group(1)


def case_layout(a, tmp):
    need("dpkg-deb", "readelf")
    first, _ = debs(a)
    listing = run(["dpkg-deb", "-c", first]).stdout.splitlines()
    entries = {}
    for line in listing:
        parts = line.split(None, 5)
        check(len(parts) == 6, f"odd dpkg-deb -c line: {line!r}")
        mode, owner, path = parts[0], parts[1], parts[5].split(" -> ")[0]
        entries[path.rstrip("/") or "."] = (mode, owner)
        check(owner == "root/root", f"{path} owned by {owner}, not root/root")
    for p in EXPECTED:
        check(p in entries, f"{p} not in the package; it has:\n" + "\n".join(sorted(entries)))
    for p in ("./usr/bin/sphered", "./usr/bin/sphered-calibrate"):
        check(entries[p][0] == "-rwxr-xr-x", f"{p} mode {entries[p][0]}")
    for bad in ("./usr/local", "./usr/bin/sphered-fake-camera", "./usr/bin/accuracy-report", "./usr/lib/debug"):
        check(not any(e == bad or e.startswith(bad + "/") for e in entries), f"{bad} must not be in the package")
    # Control: conffiles = everything under /etc; maintainer scripts present and executable.
    ctl = os.path.join(tmp, "control")
    run(["dpkg-deb", "-e", first, ctl])
    conffiles = open(os.path.join(ctl, "conffiles")).read().split()
    etc = sorted(e[1:] for e in entries if e.startswith("./etc/") and not entries[e][0].startswith("d"))
    check(sorted(conffiles) == etc, f"conffiles {conffiles} != files under /etc {etc}")
    for s in ("postinst", "prerm", "postrm"):
        p = os.path.join(ctl, s)
        check(os.path.isfile(p) and os.stat(p).st_mode & 0o777 == 0o755, f"control/{s} missing or not 0755")
        text = "\n".join(line for line in open(p).read().splitlines() if not line.lstrip().startswith("#"))
        # Policy: enable / start nothing unasked (try-restart on upgrade only restarts a running service).
        for forbidden in (r"systemctl\s+(--\S+\s+)*(enable|start|restart)\b", r"deb-systemd-helper\s+enable",
                          r"deb-systemd-invoke\s+(start|restart)\b"):
            check(not re.search(forbidden, text), f"control/{s} matches {forbidden!r}: it must not enable or start")
    # Stripped binaries; their debug symbols, by build id, in the dbgsym package.
    root = os.path.join(tmp, "root")
    run(["dpkg-deb", "-x", first, root])
    elves = elf_files(root)
    check(len(elves) >= 2, f"ELF files in the package: {elves}")
    ddeb = glob.glob(os.path.join(os.path.dirname(first), "sphered-dbgsym_*.ddeb"))
    check(len(ddeb) == 1, "no dbgsym package")
    dbg = run(["dpkg-deb", "-c", ddeb[0]]).stdout
    for e in elves:
        sections = run(["readelf", "-S", "-W", e]).stdout
        check(".debug_info" not in sections and ".symtab" not in sections, f"{e} is not stripped")
        bid = build_id(e)
        check(f"./usr/lib/debug/.build-id/{bid[:2]}/{bid[2:]}.debug" in dbg,
              f"{os.path.basename(e)} (build id {bid}): no debug file in {os.path.basename(ddeb[0])}")
    # Depends: generated by dpkg-shlibdeps, so every NEEDED library's package is in it.
    depends = pkg_field(first, "Depends")
    print(f"Depends: {depends}")
    dep_names = {d.strip().split()[0] for alt in depends.split(",") for d in alt.split("|")}
    needed = set()
    for e in elves:
        needed |= set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", run(["readelf", "-d", e]).stdout))
    resolved = {}
    for e in elves:
        for m in re.finditer(r"^\s*(\S+) => (/\S+)", run(["ldd", e]).stdout, re.M):
            resolved[m.group(1)] = m.group(2)
    missing = []
    for soname in sorted(needed):
        check(soname in resolved, f"ldd does not resolve {soname}")
        path = resolved[soname]
        candidates = [path, os.path.realpath(path)]
        candidates += [c[4:] if c.startswith("/usr/") else "/usr" + c for c in list(candidates)]
        for c in candidates:
            owner = run(["dpkg", "-S", c], ok=False)
            if owner.returncode == 0:
                break
        check(owner.returncode == 0, f"no Debian package owns {path} ({soname})")
        pkg = owner.stdout.split(":")[0].strip()
        # The shlibs file may name a virtual package the owner provides (libspdlog1.10 -> libspdlog1.10-fmt9).
        provides = run(["dpkg-query", "-W", "-f=${Provides}", pkg]).stdout
        names = {pkg} | {p.strip().split()[0] for p in provides.split(",") if p.strip()}
        if not names & dep_names:
            missing.append(f"{soname} ({pkg})")
    check(not missing, f"libraries the binaries need whose package is not in Depends: {missing}")
    check(pkg_field(first, "Maintainer") and pkg_field(first, "Description"), "no Maintainer / Description")


# --- install / upgrade / remove / purge (root) ----------------------------------

def status(pkg="sphered"):
    r = run(["dpkg-query", "-W", "-f=${Status} ${Version}", pkg], ok=False)
    return r.stdout.strip() if r.returncode == 0 else ""


def dpkg(*args):
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    # stdin is /dev/null: a conffile prompt would fail the command, not hang.
    return run(["dpkg", *args], env=env, timeout=300)


EDIT = "# edited by tests/package/test_package.py\n"


def case_install(a, tmp):
    if os.geteuid() != 0:
        skip("installing the package needs root (CI runs the suite as root on a throwaway machine)")
    need("dpkg", "dpkg-query")
    have = status()
    if have and "not-installed" not in have:
        skip(f"a sphered package is already on this machine ({have}); not touching it")
    first, second = debs(a)
    try:
        install_upgrade_remove_purge(a, first, second)
    finally:
        if status() and "not-installed" not in status():
            run(["dpkg", "--purge", "sphered"], ok=False)


def smoke_run_sim():
    import json
    import select
    import signal
    p = subprocess.Popen(["/usr/bin/sphered", "--config", "/usr/share/sphered/sphered-sim.yaml"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([p.stdout], [], [], 60)
        check(ready, "the installed sphered printed no result within 60 s")
        line = json.loads(p.stdout.readline())
        check(line.get("status") == "ok" and len(line.get("spheres", [])) == 3, f"first result: {line}")
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=20)
        check(p.returncode == 0 and "final stats" in err, f"SIGTERM: exit {p.returncode}\n{err}")
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def install_upgrade_remove_purge(a, first, second):
    r = dpkg("-i", first)
    print(r.stdout.strip(), r.stderr.strip(), sep="\n")
    check(status().startswith("install ok installed"), f"after dpkg -i: {status()!r}")
    # The files, the user and its folders.
    for p in ("/usr/bin/sphered", "/usr/bin/sphered-calibrate", "/etc/sphered/sphered.yaml",
              "/usr/lib/systemd/system/sphered.service", "/usr/lib/sysusers.d/sphered.conf",
              "/usr/lib/tmpfiles.d/sphered.conf", "/usr/lib/sysctl.d/60-sphered.conf",
              "/usr/lib/udev/rules.d/70-sphered-u3v.rules", "/usr/share/man/man5/sphered.yaml.5.gz"):
        check(os.path.isfile(p), f"{p} not installed")
    try:
        user = pwd.getpwnam("sphered")
    except KeyError:
        raise Failure("postinst did not create the sphered user")
    check(user.pw_uid < 1000 and user.pw_dir == "/var/lib/sphered", f"sphered user: {user}")
    grp.getgrnam("sphered")
    for d in ("/var/lib/sphered", "/var/log/sphered"):
        check(os.path.isdir(d) and os.stat(d).st_uid == user.pw_uid, f"{d} missing or not owned by sphered")
    if "could not apply" not in r.stderr:
        with open("/proc/sys/net/core/rmem_max") as f:
            check(int(f.read()) >= 33554432, "postinst did not apply net.core.rmem_max")
    # Nothing enabled or started.
    wants = glob.glob("/etc/systemd/system/*.wants/sphered.service")
    check(not wants, f"the package enabled the service: {wants}")
    if shutil.which("systemctl"):
        en = run(["systemctl", "is-enabled", "sphered.service"], ok=False)
        check(en.stdout.strip() in ("disabled", ""), f"systemctl is-enabled: {en.stdout.strip()!r}")
    unit = open("/usr/lib/systemd/system/sphered.service").read()
    check("ExecStart=/usr/bin/sphered --config /etc/sphered/sphered.yaml" in unit, "installed unit's ExecStart")
    # The installed programs run (their libraries came with Depends) and the
    # shipped real-camera config asks for a calibration.
    v = run(["/usr/bin/sphered", "--version"])
    check(v.stdout.startswith("sphered "), v.stdout)
    c = run(["/usr/bin/sphered", "--config", "/etc/sphered/sphered.yaml", "--check-config"], ok=False)
    check(c.returncode == 2 and "sphered-calibrate" in c.stderr, f"uncalibrated config: {c.returncode} {c.stderr}")
    run(["/usr/bin/sphered", "--config", "/usr/share/sphered/sphered-sim.yaml", "--check-config"])
    run(["/usr/bin/sphered-calibrate", "--version"])
    # The stripped, installed daemon measures: the shipped simulator config, one result, SIGTERM.
    smoke_run_sim()
    # The administrator edits the config and calibrates.
    with open("/etc/sphered/sphered.yaml", "a") as f:
        f.write(EDIT)
    with open("/etc/sphered/calibration.yaml", "w") as f:
        f.write("calibration:\n  camera_matrix: [[2303.0, 0, 1344.9], [0, 2303.6, 1011.0], [0, 0, 1]]\n"
                "  image_size: [2592, 1944]\n")

    def edit_survives(when):
        with open("/etc/sphered/sphered.yaml") as f:
            check(f.read().endswith(EDIT), f"{when}: the edit of /etc/sphered/sphered.yaml was lost")
        check(os.path.isfile("/etc/sphered/calibration.yaml"), f"{when}: calibration.yaml lost")
        check(not glob.glob("/etc/sphered/*.dpkg-*"), f"{when}: {glob.glob('/etc/sphered/*.dpkg-*')}")

    dpkg("-i", first)          # the same package again
    check(status().startswith("install ok installed"), f"reinstall: {status()!r}")
    edit_survives("reinstalling the same package")
    dpkg("-i", second)         # a newer version
    check(status() == f"install ok installed {pkg_field(second, 'Version')}", f"upgrade: {status()!r}")
    edit_survives("upgrading")
    c = run(["/usr/bin/sphered", "--config", "/etc/sphered/sphered.yaml", "--check-config"], ok=False)
    check(c.returncode == 0, f"calibrated config after the upgrade: {c.returncode} {c.stderr}")
    with open("/var/log/sphered/output.jsonl", "w") as f:
        f.write("{}\n")        # state the service would have written
    # Remove: the program goes, the administrator's files stay.
    dpkg("-r", "sphered")
    check(status().startswith("deinstall ok config-files"), f"after dpkg -r: {status()!r}")
    check(not os.path.exists("/usr/bin/sphered"), "dpkg -r left /usr/bin/sphered")
    check(not os.path.exists("/usr/lib/systemd/system/sphered.service"), "dpkg -r left the unit")
    edit_survives("dpkg -r")
    check(os.path.isfile("/var/log/sphered/output.jsonl"), "dpkg -r removed the service's output")
    # Purge: the configuration and the state go too.
    dpkg("-P", "sphered")
    check(status() == "" or "not-installed" in status(), f"after dpkg -P: {status()!r}")
    for p in ("/etc/sphered", "/var/lib/sphered", "/var/log/sphered"):
        check(not os.path.exists(p), f"dpkg -P left {p}")


CASES = {"build": case_build, "lintian": case_lintian, "layout": case_layout, "install": case_install}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build-dir", required=True)
    ap.add_argument("--source-dir", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("case", choices=sorted(CASES))
    a = ap.parse_args()
    a.build_dir, a.work = os.path.abspath(a.build_dir), os.path.abspath(a.work)
    with tempfile.TemporaryDirectory(prefix="sphered-package-") as tmp:
        try:
            CASES[a.case](a, tmp)
        except Failure as e:
            print(f"FAIL {a.case}: {e}", file=sys.stderr)
            return 1
    print(f"PASS {a.case}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
