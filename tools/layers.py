#!/usr/bin/env python3
"""Checks the library's declared layer order: `src/lib.rs` lists its top-level modules from
the bottom layer up ("Modules from the bottom layer up ...: `a`, `b`, ..."), and each module
may import (`crate::x`) only modules listed before it. Prints every upward import and exits 1
if there is one (or a module of src/ that the list leaves out); a cycle is always an upward
import, so this is stricter than a cycle check. Test modules (`#[cfg(test)] mod tests`) and
comments are left out.

    python3 tools/layers.py [src]
"""
import os
import re
import sys

src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "src")
lib = open(os.path.join(src, "lib.rs"), encoding="utf-8").read()
doc = "\n".join(l[3:] for l in lib.splitlines() if l.startswith("//!"))
m = re.search(r"bottom layer up[^:]*:(.*?)\.\s", doc, re.S)
if not m:
    sys.exit("tools/layers.py: src/lib.rs states no layer order")
order = re.findall(r"`([a-z_][a-z0-9_]*)`", m.group(1))
rank = {name: i for i, name in enumerate(order)}

mods = {}
for entry in os.listdir(src):
    p = os.path.join(src, entry)
    if entry.endswith(".rs") and entry not in ("lib.rs", "main.rs"):
        mods[entry[:-3]] = [p]
    elif os.path.isdir(p) and entry != "bin":
        mods[entry] = [os.path.join(d, f) for d, _, fs in os.walk(p) for f in fs if f.endswith(".rs")]

bad = []
for name in sorted(mods):
    if name not in rank:
        bad.append(f"src/{name}: not in src/lib.rs's layer order")
pat = re.compile(r"crate::([a-z_][a-z0-9_]*)")
grp = re.compile(r"use\s+crate::\{([^}]*)\}", re.S)
for name, files in sorted(mods.items()):
    if name not in rank:
        continue
    for f in files:
        text = open(f, encoding="utf-8", errors="replace").read()
        text = re.sub(r"//[^\n]*", "", text)
        text = re.split(r"#\[cfg\(test\)\]\s*mod\s+tests", text)[0]
        used = set(pat.findall(text))
        for g in grp.findall(text):
            used |= {x.strip().split("::")[0] for x in g.split(",") if x.strip()}
        for u in sorted(used):
            if u in rank and u != name and rank[u] > rank[name]:
                bad.append(f"{os.path.relpath(f, os.path.join(src, '..'))}: `{name}` imports `{u}`, a layer above it")
for b in bad:
    print(b)
if bad:
    sys.exit(1)
print(f"layers: {len(order)} modules, no upward import")
