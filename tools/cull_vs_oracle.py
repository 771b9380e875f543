#!/usr/bin/env python3
"""Bricks read per frame by each culling mode against the exact oracle's visible set.

For each STORE:TF pair, renders N seeded random views (uniform on the sphere, orthographic,
512x512 unless --size) in fresh processes (cold caches: bricks read = bricks cast), once per
mode, and prints a markdown table: the median over the views of the bricks each mode reads,
and the median of its per-view ratio to the oracle's. Modes that need POFs are skipped
("n/a") when the store has none for the TF. --detail FILE appends one row per view and mode
(bricks cast, bricks read from the store, culled by cause) to FILE, to see which views miss.

    tools/cull_vs_oracle.py --pofvol target/release/pofvol \\
        ct.store:tf/cthead.json chest.store:tf/chest.json ... [--views 8] [--seed 1]
"""
import argparse
import json
import math
import os
import random
import statistics
import subprocess
import sys
import tempfile

# The oracle first: the per-view detail rows give each mode's ratio to it.
MODES = ["exact", "pof", "feedback"]


def views(n, seed):
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        theta = math.degrees(math.acos(rng.uniform(-1.0, 1.0)))
        out.append((round(theta, 2), round(rng.uniform(0.0, 360.0), 2)))
    return out


def render(pofvol, store, tf, theta, phi, cull, size, extra, tmp):
    stats = os.path.join(tmp, "stats.json")
    cmd = [pofvol, "render", store, "--tf", tf, "--theta", str(theta), "--phi", str(phi),
           "--size", size, "--cull", cull, "-o", os.path.join(tmp, "img.png"),
           "--stats", stats] + extra
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        return None, r.stderr.strip()
    with open(stats) as f:
        return json.load(f), None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("pairs", nargs="+", help="STORE:TF")
    ap.add_argument("--pofvol", default="target/release/pofvol")
    ap.add_argument("--views", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--extra", default="", help="more render flags, space-separated")
    ap.add_argument("--detail", help="append per-view rows (markdown) to this file")
    ap.add_argument("--no-header", action="store_true", help="rows only (to extend a table)")
    a = ap.parse_args()
    extra = a.extra.split()
    if not a.no_header:
        print("| data | pof | feedback | exact (oracle) | pof / oracle | feedback / oracle |")
        print("|---|---|---|---|---|---|")
    detail = open(a.detail, "a") if a.detail else None
    if detail and detail.tell() == 0:
        detail.write("| data | theta | phi | mode | bricks cast | read (cache misses) "
                     "| / oracle | culled POF | culled feedback | terminated |\n"
                     "|---|---|---|---|---|---|---|---|---|---|\n")
    with tempfile.TemporaryDirectory() as tmp:
        for pair in a.pairs:
            store, tf = pair.rsplit(":", 1)
            read = {m: [] for m in MODES}
            ratio = {m: [] for m in MODES}
            skipped = set()
            for theta, phi in views(a.views, a.seed):
                got = {}
                for m in MODES:
                    if m in skipped:
                        continue
                    st, err = render(a.pofvol, store, tf, theta, phi, m, a.size, extra, tmp)
                    if st is None:
                        print(f"{store} {m}: {err}", file=sys.stderr)
                        skipped.add(m)
                        continue
                    got[m] = st["bricks_cast"]
                    # A fresh process starts cold: every brick cast is read from the store.
                    if st.get("cache_misses", st["bricks_cast"]) != st["bricks_cast"]:
                        print(f"{store} {m} ({theta}, {phi}): {st['cache_misses']} bricks "
                              f"read, {st['bricks_cast']} cast", file=sys.stderr)
                    if detail:
                        ex = got.get("exact")
                        detail.write(
                            f"| {os.path.basename(store)} | {theta} | {phi} | {m} "
                            f"| {st['bricks_cast']} | {st.get('cache_misses', 'n/a')} "
                            f"| {st['bricks_cast'] / ex if ex else float('nan'):.3f} "
                            f"| {st.get('bricks_culled_pof', 'n/a')} "
                            f"| {st.get('bricks_culled_feedback', 'n/a')} "
                            f"| {st.get('bricks_terminated', 'n/a')} |\n")
                        detail.flush()
                for m, n in got.items():
                    read[m].append(n)
                    if got.get("exact"):
                        ratio[m].append(n / got["exact"])

            def med(xs, fmt):
                return fmt.format(statistics.median(xs)) if xs else "n/a"

            name = os.path.basename(store)
            print(f"| {name} | {med(read['pof'], '{:.0f}')} | {med(read['feedback'], '{:.0f}')}"
                  f" | {med(read['exact'], '{:.0f}')} | {med(ratio['pof'], '{:.3f}')}"
                  f" | {med(ratio['feedback'], '{:.3f}')} |", flush=True)


if __name__ == "__main__":
    main()
