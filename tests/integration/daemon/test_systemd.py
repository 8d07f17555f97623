#!/usr/bin/python3
"""Checks of the shipped systemd integration.

  verify    systemd-analyze verify on systemd/sphered.service (ExecStart pointed at
            the built binary): any output text at all is a failure, not only the
            exit code.
  security  systemd-analyze security --offline=yes: overall exposure must stay at
            or below THRESHOLD (and every setting the issue asks for is present).
  install   DESTDIR=<tmp> cmake --install: the binary, config, unit, sysusers,
            tmpfiles, sysctl and udev files and the man pages land where they
            should; a second install keeps an edited sphered.yaml (the shipped
            one goes beside it as sphered.yaml.new); --prefix P points the
            unit at P/bin/sphered.

    test_systemd.py --sphered PATH --source-dir DIR --build-dir DIR CASE
Exit 0 = pass, 1 = fail, 77 = skipped (systemd-analyze missing).
"""
import os
import re
import shutil
import subprocess
import sys

from case_runner import check, run_cases

THRESHOLD = 2.5  # "OK" on systemd's scale; the unit scores about 1.7




def unit_for_test(a, tmp):
    """The shipped unit with ExecStart pointing at the built binary (verify checks it exists)."""
    with open(os.path.join(a.source_dir, "systemd", "sphered.service")) as f:
        text = f.read()
    check("ExecStart=/usr/bin/sphered " in text, "unit has no ExecStart=/usr/bin/sphered")
    text = text.replace("ExecStart=/usr/bin/sphered ", f"ExecStart={os.path.abspath(a.sphered)} ")
    path = os.path.join(tmp, "sphered.service")
    with open(path, "w") as f:
        f.write(text)
    return path, text


def need_analyze():
    if not shutil.which("systemd-analyze"):
        print("SKIP: systemd-analyze not installed")
        sys.exit(77)


def case_verify(a, tmp):
    need_analyze()
    path, _ = unit_for_test(a, tmp)
    # Documentation=man:... is checked with `man`: give it the repository's pages (they are not installed yet).
    mandir = os.path.join(tmp, "man")
    for page in os.listdir(os.path.join(a.source_dir, "man")):
        section = os.path.join(mandir, "man" + page.rsplit(".", 1)[1])
        os.makedirs(section, exist_ok=True)
        shutil.copy(os.path.join(a.source_dir, "man", page), section)
    env = dict(os.environ, SYSTEMD_LOG_LEVEL="notice", MANPATH=mandir)
    r = subprocess.run(["systemd-analyze", "verify", path], capture_output=True, text=True, env=env, timeout=60)
    out = (r.stdout + r.stderr).strip()
    check(r.returncode == 0, f"systemd-analyze verify exit {r.returncode}: {out}")
    check(out == "", f"systemd-analyze verify printed:\n{out}")


def case_security(a, tmp):
    need_analyze()
    path, text = unit_for_test(a, tmp)
    r = subprocess.run(["systemd-analyze", "security", "--offline=yes", "--no-pager", path],
                       capture_output=True, text=True, timeout=60)
    out = r.stdout + r.stderr
    m = re.search(r"Overall exposure level for \S+: ([0-9.]+)", out)
    check(m is not None, f"no overall exposure in:\n{out}")
    score = float(m.group(1))
    print(f"exposure {score} (threshold {THRESHOLD})")
    check(score <= THRESHOLD, f"exposure {score} > {THRESHOLD}:\n{out}")
    settings = dict(line.split("=", 1) for line in text.splitlines() if "=" in line and not line.startswith("#"))
    for key, want in {"Type": "notify", "Restart": "on-failure", "ProtectSystem": "strict",
                      "NoNewPrivileges": "yes"}.items():
        check(settings.get(key) == want, f"{key}={settings.get(key)} (want {want})")
    check("WatchdogSec" in settings, "no WatchdogSec=")
    check("AF_NETLINK" in settings.get("RestrictAddressFamilies", ""), "AF_NETLINK not allowed (Aravis needs it)")
    check("CAP_NET_BIND_SERVICE" not in settings.get("CapabilityBoundingSet", ""),
          "CAP_NET_BIND_SERVICE granted although modbus.port >= 1024")
    check(settings.get("User") or settings.get("DynamicUser") == "yes", "runs as root")
    # Aravis' stream thread asks for SCHED_RR priority 10 (src/capture/aravis/aravis_source.cpp):
    # real-time scheduling must be allowed up to that priority, and sched_setscheduler not filtered.
    check(settings.get("RestrictRealtime") == "no", "RestrictRealtime must be no (the GigE stream thread)")
    check(int(settings.get("LimitRTPRIO", "0")) >= 10, f"LimitRTPRIO={settings.get('LimitRTPRIO')} (want >= 10)")
    filters = [line.split("=", 1)[1].split() for line in text.splitlines() if line.startswith("SystemCallFilter=")]
    allowed_later = any("sched_setscheduler" in f for f in filters if f and not f[0].startswith("~"))
    check(allowed_later, "sched_setscheduler is not re-allowed after ~@resources")


def cmake_install(a, dest, *extra):
    env = dict(os.environ, DESTDIR=dest)
    r = subprocess.run(["cmake", "--install", a.build_dir, "--component", "daemon", *extra], capture_output=True,
                       text=True, env=env, timeout=120)
    check(r.returncode == 0, f"cmake --install failed:\n{r.stdout}\n{r.stderr}")
    return r


def case_install(a, tmp):
    dest = os.path.join(tmp, "stage")
    cmake_install(a, dest)
    cache = open(os.path.join(a.build_dir, "CMakeCache.txt")).read()
    prefix = re.search(r"^CMAKE_INSTALL_PREFIX:PATH=(.*)$", cache, re.M).group(1)
    confdir = re.search(r"^SPHERED_CONFIG_DIR:PATH=(.*)$", cache, re.M).group(1)
    root = dest + prefix
    expect = [
        os.path.join(root, "bin", "sphered"),
        dest + confdir + "/sphered.yaml",
        os.path.join(root, "share", "sphered", "sphered-sim.yaml"),
        os.path.join(root, "lib", "systemd", "system", "sphered.service"),
        os.path.join(root, "lib", "sysusers.d", "sphered.conf"),
        os.path.join(root, "lib", "sysctl.d", "60-sphered.conf"),
        os.path.join(root, "lib", "udev", "rules.d", "70-sphered-u3v.rules"),
        os.path.join(root, "lib", "tmpfiles.d", "sphered.conf"),
        os.path.join(root, "bin", "sphered-calibrate"),
        os.path.join(root, "share", "man", "man1", "sphered.1.gz"),
        os.path.join(root, "share", "man", "man5", "sphered.yaml.5.gz"),
    ]
    for p in expect:
        check(os.path.isfile(p), f"not installed: {p}")
    check(os.access(expect[0], os.X_OK), "installed sphered is not executable")
    unit = open(expect[3]).read()
    check(f"ExecStart={prefix}/bin/sphered --config {confdir}/sphered.yaml" in unit,
          "installed unit's ExecStart does not match the install paths")
    check("net.core.rmem_max" in open(expect[5]).read(), "sysctl file does not raise net.core.rmem_max")

    # A second install must not overwrite the administrator's edit.
    conf = expect[1]
    shipped = open(conf).read()
    with open(conf, "a") as f:
        f.write("# edited by the administrator\n")
    r = cmake_install(a, dest)
    check(open(conf).read() == shipped + "# edited by the administrator\n", "second cmake --install overwrote "
          "the edited sphered.yaml")
    check(open(conf + ".new").read() == shipped, "the shipped sphered.yaml was not put beside it as .new")
    check("sphered.yaml.new" in r.stdout, f"the second install did not say it kept the file:\n{r.stdout}")
    # An unedited copy is updated in place (no .new).
    dest2 = os.path.join(tmp, "stage2")
    cmake_install(a, dest2)
    cmake_install(a, dest2)
    check(not os.path.exists(dest2 + confdir + "/sphered.yaml.new"), "unedited config got a .new beside it")

    # The unit is rewritten for the prefix it is installed to, not the configured one.
    dest3 = os.path.join(tmp, "stage3")
    cmake_install(a, dest3, "--prefix", "/opt/sphered-test")
    unit = open(dest3 + "/opt/sphered-test/lib/systemd/system/sphered.service").read()
    check("ExecStart=/opt/sphered-test/bin/sphered --config" in unit, "--prefix: the unit's ExecStart not rewritten")


CASES = {"verify": case_verify, "security": case_security, "install": case_install}


def main():
    return run_cases(CASES, "sphered-systemd-", ("--build-dir",))


if __name__ == "__main__":
    sys.exit(main())
