#!/usr/bin/env python3
"""CPU time of warm frames of several pofvol variants, alternated A/B/... in one run.

On a shared, loaded host a frame's wall time mostly measures the scheduler; the process'
user CPU time is steadier. Each round runs every variant once, in turn, on 1 thread: one
process rendering the first frame and --frames warm ones; per variant it prints the median
and the minimum over rounds of the process' user time, the median of the stats' ms_median,
and the frame's samples (read) and samples_skipped.

    tools/warm_cpu_ab.py --store ct.store --tf ../shared/peers/tf/cthead.json --rounds 7 \\
        main=/tmp/pofvol-main new=target/release/pofvol --extra "--theta 60 --phi 30"
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

import benchlib


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("variants", nargs="+", help="NAME=BINARY[,flag,...]")
    ap.add_argument("--store", required=True)
    ap.add_argument("--tf", required=True)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--extra", default="", help="flags for every run, space-separated")
    a = ap.parse_args()
    variants = benchlib.variants(a.variants)
    rows = {name: [] for name, _, _ in variants}
    with tempfile.TemporaryDirectory() as tmp:
        stats = os.path.join(tmp, "s.json")
        for _ in range(a.rounds):
            for name, binary, flags in variants:
                cmd = [binary, "render", a.store, "--tf", a.tf, "--size", a.size, "--threads",
                       "1", "--frames", str(a.frames), "-o", os.path.join(tmp, "x.png"),
                       "--stats", stats, "-q"] + flags + a.extra.split()
                p = subprocess.Popen(cmd, stderr=subprocess.PIPE)
                _, status, usage = os.wait4(p.pid, 0)
                if status != 0:
                    sys.exit(f"{name} failed: {p.stderr.read().decode().strip()}")
                with open(stats) as f:
                    s = json.load(f)
                rows[name].append((usage.ru_utime, s["ms_median"], s["samples"],
                                   s.get("samples_skipped", 0)))
    first = statistics.median(r[0] for r in rows[variants[0][0]])
    print("| variant | user s (median) | user s (min) | / first | ms_median | samples | samples_skipped |")
    print("|---|---|---|---|---|---|---|")
    for name, _, _ in variants:
        r = rows[name]
        u = statistics.median(x[0] for x in r)
        print(f"| {name} | {u:.3f} | {min(x[0] for x in r):.3f} | {u / first:.2f} | "
              f"{statistics.median(x[1] for x in r):.1f} | {r[0][2]} | {r[0][3]} |")


if __name__ == "__main__":
    main()
