#!/usr/bin/python3
"""The include graph obeys the layers (docs/architecture.md).

Every source and header under src/<layer>/ may include only its own layer's
headers, the headers of the layers below it (as src/<layer>/CMakeLists.txt
names them in DEPENDS, transitively) and the shared contracts in
include/sphered/. The shared contracts include only each other. The linker
already refuses an upward call (the sphered_linkcheck_<layer> targets); this
catches what the linker cannot see: an upward include of inline code or types.

Exit 0 and a summary when the graph is clean, 1 with every offending line.
"""
import pathlib
import re
import sys

def self_test(real_root):
    """The checker must refuse a back-edge: copy the layer files, add one, expect exit 1."""
    import shutil, subprocess, tempfile
    with tempfile.TemporaryDirectory() as tmp:
        t = pathlib.Path(tmp)
        for cml in (real_root / "src").glob("*/CMakeLists.txt"):
            (t / cml.relative_to(real_root)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(cml, t / cml.relative_to(real_root))
        (t / "include").mkdir()
        (t / "src/measure/bad.cpp").write_text('#include "modbus/server.hpp"\n')
        (t / "src/modbus/server.hpp").write_text("#pragma once\n")
        r = subprocess.run([sys.executable, __file__, str(t)], capture_output=True, text=True)
        if r.returncode != 1 or "layer 'measure' includes \"modbus/server.hpp\"" not in r.stdout:
            print("self-test FAILED: a measure -> modbus include was not refused:\n" + r.stdout)
            sys.exit(1)
    print("self-test: a back-edge is refused")

if len(sys.argv) > 1 and sys.argv[1] == "--self-test":
    self_test(pathlib.Path(sys.argv[2]))
    sys.exit(0)

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2])
src = root / "src"
include_re = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)
depends_re = re.compile(r"sphered_add_layer\(\s*(\w+)(.*?)\)", re.S)

declared = {}
for cml in sorted(src.glob("*/CMakeLists.txt")):
    text = re.sub(r"#[^\n]*", "", cml.read_text())  # CMake comments may hold parentheses
    for m in depends_re.finditer(text):
        body = m.group(2)
        deps = re.search(r"DEPENDS\s+([\w\s]+?)(?:\n\s*[A-Z_]+\s|\Z)", body + "\n")
        declared[m.group(1)] = deps.group(1).split() if deps else []
if "-v" in sys.argv:
    print(declared)
if not declared:
    print(f"no layers found under {src}")
    sys.exit(1)

def closure(layer, seen=None):
    seen = set() if seen is None else seen
    for d in declared.get(layer, []):
        if d not in seen:
            seen.add(d)
            closure(d, seen)
    return seen

errors = []
files = 0
for f in sorted(list(src.rglob("*.cpp")) + list(src.rglob("*.hpp")) + list((root / "include").rglob("*.hpp"))):
    rel = f.relative_to(root)
    parts = rel.parts
    if parts[0] == "include":
        owner, allowed = None, set()
    elif len(parts) >= 3:
        owner = parts[1]
        if owner not in declared:
            errors.append(f"{rel}: folder src/{owner} is not a declared layer")
            continue
        allowed = closure(owner) | {owner}
    else:
        owner, allowed = "main", set(declared)  # src/main.cpp sits on top of everything
    files += 1
    text = f.read_text(errors="replace")
    for m in include_re.finditer(text):
        inc = m.group(1)
        line = text.count("\n", 0, m.start()) + 1
        if inc.startswith("sphered/"):
            continue  # a shared contract: anyone may include it
        target = inc.split("/")[0]
        if "/" not in inc:
            if not (f.parent / inc).exists():
                errors.append(f"{rel}:{line}: \"{inc}\" is neither beside the file nor a layer path")
            continue
        if target not in declared:
            if (f.parent / inc).exists():
                continue
            errors.append(f"{rel}:{line}: \"{inc}\" names no layer")
        elif owner is None:
            errors.append(f"{rel}:{line}: a shared contract includes the layer header \"{inc}\"")
        elif target not in allowed:
            errors.append(f"{rel}:{line}: layer '{owner}' includes \"{inc}\" of layer '{target}', "
                          f"which is not below it (it may use: {', '.join(sorted(allowed - {owner})) or 'nothing'})")

if errors:
    print("\n".join(errors))
    sys.exit(1)
order = sorted(declared, key=lambda l: len(closure(l)))
print(f"layering clean: {files} files, {len(declared)} layers ({', '.join(order)})")
