#!/usr/bin/env python3
"""Warm frame times of several pofvol variants, alternated A/B/... in one run.

A variant is NAME=BINARY[,flag,flag...]. Each round runs every variant once, in turn: one
process rendering the first frame and then --frames N warm ones (the stats' ms_median is
the median of the warm frames); --extra flags go to every run. Prints one line per run and,
per variant, the median over rounds of ms_median, bricks_cast and that median over the
first variant's.

    tools/warm_ab.py --store ct.store --tf ../shared/peers/tf/cthead.json --rounds 6 \\
        before=/work/pofvol-before-stream main=/tmp/pofvol-main \\
        after=target/release/pofvol pof=target/release/pofvol,--cull,pof \\
        --extra "--theta 60 --phi 30"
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
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--extra", default="", help="flags for every run, space-separated")
    ap.add_argument("--moving", type=float, metavar="DEG",
                    help="a moving camera instead: the first frame, then --frames warm ones, "
                         "each DEG degrees further round the vertical axis (--orbit; no frame "
                         "repeats the last one's view); ms_median is their median ms_total")
    a = ap.parse_args()
    variants = benchlib.variants(a.variants)
    rows = {name: [] for name, _, _ in variants}
    with tempfile.TemporaryDirectory() as tmp:
        stats = os.path.join(tmp, "s.json")
        for r in range(a.rounds):
            for name, binary, flags in variants:
                cmd = [binary, "render", a.store, "--tf", a.tf, "--size", a.size,
                       "--stats", stats] + flags + a.extra.split()
                if a.moving:
                    steps = round(360 / a.moving)
                    cmd += ["--orbit", str(steps), "--frame-range", f"0..{a.frames + 1}",
                            "-o", os.path.join(tmp, "f%04d.png")]
                else:
                    cmd += ["--frames", str(a.frames), "-o", os.path.join(tmp, "x.png")]
                p = subprocess.run(cmd, capture_output=True, text=True)
                if p.returncode != 0:
                    sys.exit(f"{name} failed: {p.stderr.strip()}")
                with open(stats) as f:
                    if a.moving:
                        # One line per frame: the warm ones are all after the first.
                        frames = [json.loads(line) for line in f if line.strip()]
                        st = frames[0]
                        warm = frames[1:]
                        st["ms_median"] = statistics.median(x["ms_total"] for x in warm)
                        st["warm_stages"] = {k: statistics.median(x[k] for x in warm)
                                             for k in ("ms_order", "ms_cull", "ms_io",
                                                       "ms_raycast")}
                    else:
                        st = json.load(f)
                rows[name].append(st)
                print(f"round {r} {name}: ms_median {st['ms_median']:.1f}, "
                      f"bricks_cast {st.get('bricks_cast', st.get('bricks_visible'))}",
                      flush=True)
    base = statistics.median(s["ms_median"] for s in rows[variants[0][0]])
    stages = ["ms_order", "ms_cull", "ms_io", "ms_raycast"]
    print("\n| variant | ms_median (median of rounds) | bricks cast | / first | "
          + " | ".join(stages) + " |")
    print("|---|---|---|---|" + "---|" * len(stages))
    for name, _, _ in variants:
        med = statistics.median(s["ms_median"] for s in rows[name])
        cast = statistics.median(s.get("bricks_cast", s.get("bricks_visible")) for s in rows[name])
        # Binaries older than the warm_stages stat show "-".
        parts = []
        for k in stages:
            got = [s["warm_stages"][k] for s in rows[name] if "warm_stages" in s]
            parts.append(f"{statistics.median(got):.1f}" if got else "-")
        print(f"| {name} | {med:.1f} | {cast:.0f} | {med / base:.2f} | " + " | ".join(parts) + " |")


if __name__ == "__main__":
    main()
