#!/usr/bin/env python3
"""Accuracy under a sharp TF on CThead: post against pre-integration, step by step.

The TF is an iso-like opacity spike about 1% of the value range wide at the bone boundary
and a thin skin spike (written to OUT/sharp.json). For N seeded random views it renders the
judge (`pofvol render --reference`, post-classified at step 1/16) and measures against it
(`pofvol compare --json`): the f64 reference post-classified at steps 0.25/0.5/1 and
pre-integrated at 0.5/1/2, and the casters (the default `--classify auto`, and post) at
steps 0.25/0.5/1 (and 2), and pre at 0.5/1/2, with their warm frame time (the median of --frames warm frames, --cull
none, --lod 0 as the references) and samples; a caster row's classify reads REQUESTED->USED (from the stats).

    tools/sharp_tf_psnr.py --bin target/release/pofvol --out /tmp/sharp [--views 4]
        [--seed 1] [--size 128x128] [--frames 10] [--apron 2]

Writes OUT/sharp_tf_psnr.csv (view, theta, phi, renderer, classify, step, psnr, ms, samples)
and prints the mean PSNR (and the casters' median ms) per (renderer, classify, step).
"""
import argparse
import csv
import json
import math
import os
import random
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RAW = os.path.join(ROOT, "..", "shared", "data", "cthead_256x256x113_uint16.raw")

# CThead's values run 0..~3272: 1% is ~33. An iso spike where bone starts, a thin skin spike.
SHARP_TF = {
    "bases": [
        {"name": "iso", "opacity": [[1584, 0.0], [1600, 0.9], [1616, 0.0]],
         "color": [[1584, 1.0, 0.95, 0.85], [1616, 1.0, 0.95, 0.85]]},
        {"name": "skin", "opacity": [[992, 0.0], [1000, 0.3], [1008, 0.0]],
         "color": [[992, 0.9, 0.6, 0.5], [1008, 0.9, 0.6, 0.5]]},
    ],
    "weights": [1.0, 1.0],
}

JUDGE_STEP = 1.0 / 16.0
REFERENCE = [("post", 0.25), ("post", 0.5), ("post", 1.0), ("pre", 0.5), ("pre", 1.0), ("pre", 2.0)]
CASTERS = [("auto", 0.25), ("auto", 0.5), ("auto", 1.0), ("auto", 2.0),
           ("post", 0.25), ("post", 0.5), ("post", 1.0),
           ("pre", 0.5), ("pre", 1.0), ("pre", 2.0)]


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    return r.stdout


def views(n, seed):
    """Seeded views uniform on the sphere: (theta, phi) in degrees."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        theta = math.degrees(math.acos(1 - 2 * rng.random()))
        phi = rng.uniform(-180, 180)
        out.append((round(theta, 2), round(phi, 2)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--size", default="128x128")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--judge-step", type=float, default=JUDGE_STEP,
                    help="the judge's step (post-classified f64 reference; 1/16 by default; "
                         "1/64 is converged to ~56 dB under this TF)")
    ap.add_argument("--apron", type=int, default=2,
                    help="the store's apron (2: a segment's front at a brick entry is read "
                         "from the brick's own voxels at step <= 1)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    store = os.path.join(a.out, f"cthead_apron{a.apron}.store")
    if not os.path.exists(store):
        run([a.bin, "convert", RAW, "-o", store, "--spacing", "1", "1", "2",
             "--apron", str(a.apron)])
    tf = os.path.join(a.out, "sharp.json")
    with open(tf, "w") as f:
        json.dump(SHARP_TF, f)
    rows = []
    for vi, (theta, phi) in enumerate(views(a.views, a.seed)):
        base = [a.bin, "render", store, "--tf", tf, "--theta", str(theta), "--phi", str(phi),
                "--size", a.size, "-q"]
        judge = os.path.join(a.out, f"judge_{a.size}_{theta}_{phi}_{a.judge_step}.pfm")
        if not os.path.exists(judge):
            run(base + ["--reference", "--classify", "post", "--step", str(a.judge_step),
                        "-o", judge])

        def measure(img):
            c = json.loads(run([a.bin, "compare", img, judge, "--json"]))
            return c["psnr"]

        for classify, step in REFERENCE:
            img = os.path.join(a.out, f"ref_{vi}_{classify}_{step}.pfm")
            run(base + ["--reference", "--classify", classify, "--step", str(step), "-o", img])
            rows.append((vi, theta, phi, "reference", classify, step, measure(img), "", ""))
        for classify, step in CASTERS:
            img = os.path.join(a.out, f"cast_{vi}_{classify}_{step}.pfm")
            st = os.path.join(a.out, "stats.json")
            # Level 0, as the references: --lod auto would draw coarse levels at small sizes.
            run(base + ["--classify", classify, "--step", str(step), "--frames", str(a.frames),
                        "--cull", "none", "--lod", "0", "-o", img, "--stats", st])
            with open(st) as f:
                s = json.load(f)
            rows.append((vi, theta, phi, "caster", f"{classify}->{s['classify']}", step,
                         measure(img), s["ms_median"], s["samples"]))
    with open(os.path.join(a.out, "sharp_tf_psnr.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["view", "theta", "phi", "renderer", "classify", "step", "psnr", "ms",
                    "samples"])
        w.writerows(rows)
    keys = []
    for r in rows:
        k = (r[3], r[4], r[5])
        if k not in keys:
            keys.append(k)
    print("renderer  classify     step   mean dB   median ms  samples")
    for k in keys:
        sel = [r for r in rows if (r[3], r[4], r[5]) == k]
        db = statistics.mean(min(r[6], 99.0) for r in sel)
        ms = statistics.median(r[7] for r in sel) if sel[0][7] != "" else float("nan")
        smp = statistics.median(r[8] for r in sel) if sel[0][8] != "" else 0
        print(f"{k[0]:9} {k[1]:12} {k[2]:5}  {db:7.2f}  {ms:9.1f}  {smp:9.0f}")


if __name__ == "__main__":
    main()
