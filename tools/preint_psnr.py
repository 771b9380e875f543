#!/usr/bin/env python3
"""Pre-integration against post-classification, measured with the f64 references only.

For each dataset and each of N seeded random views, renders the judge (`pofvol render
--reference`, post-classification at step 1/16) and then the f64 reference at every step of
STEPS with each classification (`--classify post|pre|pre-attenuated`), and measures each
against the judge (`pofvol compare --json`). No caster is involved: this says what
pre-integration can buy at a given step before any caster has it, and which colour (with or
without self-attenuation) to keep.

    tools/preint_psnr.py --bin target/release/pofvol --out /tmp/preint [--views 3]
        [--seed 1] [--size 96x96] [--datasets cthead,chest,tooth,phantom]

Writes OUT/preint_psnr.csv (dataset, view, theta, phi, step, classify, psnr, max_abs) and
prints the mean PSNR over views per (dataset, step, classify). Stores are made in OUT the
first time (convert, or synth for the phantom).
"""
import argparse
import csv
import json
import math
import os
import random
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(ROOT, "..", "shared", "data")

# name: (how to make the store, TF)
DATASETS = {
    "cthead": (["convert", os.path.join(DATA, "cthead_256x256x113_uint16.raw"),
                "--spacing", "1", "1", "2"], "tf/cthead.json"),
    "chest": (["convert", os.path.join(DATA, "lidc_chest_256x256x133_uint8.raw.gz"),
               "--spacing", "1.40625", "1.40625", "2.5"], "tf/chest.json"),
    "tooth": (["convert", os.path.join(DATA, "tooth_103x94x161_uint16.raw")], "tf/tooth.json"),
    "phantom": (["synth", "--dims", "128", "128", "128", "--dtype", "u16"], "tf/phantom.json"),
}

STEPS = [0.5, 1.0, 2.0, 4.0]
CLASSIFY = ["post", "pre", "pre-attenuated"]
# Self-attenuation integrates 64 sub-segments per segment in the f64 reference: costly at
# fine steps, so it is measured on the first --att-views views at these steps only.
ATT_STEPS = [1.0, 2.0, 4.0]
JUDGE_STEP = 1.0 / 16.0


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
        z = rng.uniform(-1.0, 1.0)
        out.append((math.degrees(math.acos(z)), rng.uniform(-180.0, 180.0)))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "pofvol"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--size", default="96x96")
    ap.add_argument("--datasets", default=",".join(DATASETS))
    ap.add_argument("--att-views", type=int, default=2)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    rows = []
    for name in a.datasets.split(","):
        make, tf = DATASETS[name]
        tf = os.path.join(ROOT, tf)
        store = os.path.join(a.out, f"{name}.store")
        if not os.path.exists(store):
            run([a.bin] + make + ["-o", store])
        for v, (theta, phi) in enumerate(views(a.views, a.seed)):
            base = [a.bin, "render", store, "--tf", tf, "--theta", f"{theta:.4f}",
                    "--phi", f"{phi:.4f}", "--size", a.size, "--reference"]
            judge = os.path.join(a.out, f"{name}_v{v}_judge.pfm")
            run(base + ["--step", str(JUDGE_STEP), "-o", judge + ".png", "--float", judge])
            for step in STEPS:
                for c in CLASSIFY:
                    if c == "pre-attenuated" and (step not in ATT_STEPS or v >= a.att_views):
                        continue
                    img = os.path.join(a.out, f"{name}_v{v}_{c}_{step}.pfm")
                    run(base + ["--step", str(step), "--classify", c, "-o", img + ".png",
                                "--float", img])
                    m = json.loads(run([a.bin, "compare", img, judge, "--json"]))
                    rows.append([name, v, f"{theta:.4f}", f"{phi:.4f}", step, c,
                                 m["psnr"], m["max_abs"]])
                    print(name, v, step, c, f"{m['psnr']:.2f}", flush=True)
    with open(os.path.join(a.out, "preint_psnr.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["dataset", "view", "theta", "phi", "step", "classify", "psnr", "max_abs"])
        w.writerows(rows)
    print("\nmean PSNR (dB) over views against post at step 1/16 (pre-attenuated: first"
          f" {a.att_views} views; post and pre over the same views in brackets)")
    print("dataset  step  " + "  ".join(f"{c:>14}" for c in CLASSIFY))
    for name in a.datasets.split(","):
        for step in STEPS:
            def mean(c, views=None):
                p = [r[6] for r in rows if r[0] == name and r[4] == step and r[5] == c
                     and (views is None or r[1] < views)]
                return sum(p) / len(p) if p else float("nan")
            line = f"{name:8} {step:4}  " + "  ".join(f"{mean(c):14.2f}" for c in CLASSIFY)
            line += f"   [post {mean('post', a.att_views):.2f} pre {mean('pre', a.att_views):.2f}]"
            print(line)


if __name__ == "__main__":
    main()
