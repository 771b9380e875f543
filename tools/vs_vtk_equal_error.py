#!/usr/bin/env python3
"""pofvol against VTK's CPU ray caster at equal error, in one run.

For each dataset (CThead, the LIDC chest, a synthetic phantom) and N seeded random views on
the sphere (the same draw as tools/vs_vtk.sh), at SIZE²:

1. the judge: pofvol's f64 reference (`render --reference`) at a fine step (--ref-step,
   default 1/8 voxel), post-classified as both renderers are;
2. VTK (../shared/peers/vtk_render.py, vtkFixedPointVolumeRayCastMapper, 2 threads, median
   of --frames warm frames) at step 0.5: its PSNR against the judge fixes the error to meet;
3. pofvol with its defaults (feedback culling, `--lod auto`, `--classify auto`) at each of
   --steps and --thresholds (the opacity at which a ray stops and culling starts: the
   default 0.95 may change a pixel by 0.05, VTK stops at 0.992), median of --frames warm
   frames: its fastest setting whose PSNR is at least VTK's.

VTK and pofvol runs alternate within a view, so a busy minute hits both. The ratio of a view
is VTK's median ms over pofvol's at its fastest step meeting VTK's dB; the summary prints each
dataset's median ratio and the median over all views, and the same-step (0.5) ratio beside it.

    tools/vs_vtk_equal_error.py [--views 8] [--seed 1] [--size 512] [--frames 10]
        [--datasets cthead,chest,phantom] [--steps 0.5,0.6,0.75,1,1.25,1.5,2]
        [--thresholds 0.95,0.99] [--out DIR]

Needs the peer harness (bash ../shared/peers/setup.sh: venv in ~/.cache/pofvol-peers,
PEERS_VENV overrides) and a release build (`cargo build --release`). Writes DIR/equal_error.csv.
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
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(ROOT, "..", "shared", "data")
PEERS = os.path.join(ROOT, "..", "shared", "peers")

DATASETS = {
    # name: (raw file or None for the phantom, spacing, TF)
    "cthead": ("cthead_256x256x113_uint16.raw", "1 1 2", "tf/cthead.json"),
    "chest": ("lidc_chest_256x256x133_uint8.raw.gz", "1 1 1", "tf/chest.json"),
    "phantom": (None, "1 1 1", "tf/phantom.json"),
}
PHANTOM_DIMS = ("256", "256", "256")


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        sys.exit(f"vs_vtk_equal_error: {' '.join(cmd)}: exit {p.returncode}: {p.stderr.strip()}")
    return p.stdout


def views(n, seed):
    r = random.Random(seed)
    out = []
    for _ in range(n):
        theta = math.degrees(math.acos(1 - 2 * r.random()))
        phi = 360 * r.random()
        out.append((f"{theta:.1f}", f"{phi:.1f}"))
    return out


def psnr(pofvol, img, ref):
    return json.loads(run([pofvol, "compare", img, ref, "--json"]))["psnr"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "pofvol"))
    ap.add_argument("--views", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--ref-step", default="0.125")
    ap.add_argument("--vtk-step", default="0.5")
    ap.add_argument("--steps", default="0.5,0.6,0.75,1,1.25,1.5,2")
    ap.add_argument("--thresholds", default="0.95,0.99")
    ap.add_argument("--datasets", default="cthead,chest,phantom")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    py = os.path.join(os.environ.get("PEERS_VENV", os.path.expanduser("~/.cache/pofvol-peers")),
                      "bin", "python")
    if not os.path.exists(py):
        sys.exit(f"vs_vtk_equal_error: {py}: no peer venv (bash ../shared/peers/setup.sh)")
    settings = [(s, t) for t in a.thresholds.split(",") for s in a.steps.split(",")]
    size = f"{a.size}x{a.size}"
    work = tempfile.mkdtemp(prefix="eqerr-")
    out = a.out or work
    os.makedirs(out, exist_ok=True)
    rows = []
    for name in a.datasets.split(","):
        raw, spacing, tf = DATASETS[name]
        tf = os.path.join(ROOT, tf)
        store = os.path.join(work, f"{name}.store")
        if raw is None:
            raw = os.path.join(work, f"{name}_{'x'.join(PHANTOM_DIMS)}_uint16.raw")
            run([a.bin, "synth", "-o", raw, "--dims", *PHANTOM_DIMS])
        else:
            raw = os.path.join(DATA, raw)
        run([a.bin, "convert", raw, "-o", store, "--spacing", *spacing.split()])
        for vi, (theta, phi) in enumerate(views(a.views, a.seed)):
            cam = ["--theta", theta, "--phi", phi, "--size", size]
            ref = os.path.join(work, "ref.pfm")
            run([a.bin, "render", store, "--tf", tf, *cam, "--reference", "--step", a.ref_step,
                 "-o", os.path.join(work, "ref.png"), "--float", ref])

            def vtk():
                img = os.path.join(work, "vtk.pfm")
                o = run([py, os.path.join(PEERS, "vtk_render.py"), "--raw", raw, "--spacing",
                         *spacing.split(), "--tf", tf, "--theta", theta, "--phi", phi, "--size",
                         size, "--step", a.vtk_step, "--frames", str(a.frames), "-o",
                         os.path.join(work, "vtk.png"), "--float", img])
                ms = json.loads(o.strip().splitlines()[-1])["median_ms"]
                return ms, psnr(a.bin, img, ref)

            def ours(step, threshold):
                img = os.path.join(work, "p.pfm")
                st = os.path.join(work, "p.json")
                run([a.bin, "render", store, "--tf", tf, *cam, "--step", step, "--threshold",
                     threshold, "--frames",
                     str(a.frames), "-o", os.path.join(work, "p.png"), "--float", img,
                     "--stats", st])
                with open(st) as f:
                    s = json.load(f)
                return s["ms_median"], psnr(a.bin, img, ref), s.get("samples")

            vtk_ms, vtk_db = vtk()
            cands = []
            for i, (step, threshold) in enumerate(settings):
                ms, db, samples = ours(step, threshold)
                cands.append((f"{step}@T{threshold}", ms, db, samples, float(step)))
                if i == len(settings) // 2:
                    # A second VTK run mid-way: the two medians bracket the minutes ours ran in.
                    vtk_ms = statistics.median([vtk_ms, vtk()[0]])
            meeting = [c for c in cands if c[2] >= vtk_db]
            best = min(meeting, key=lambda c: c[1]) if meeting else None
            # The same step at the default threshold (the first of --thresholds).
            same = next((c for c in cands if c[4] == float(a.vtk_step)), None)
            row = {
                "dataset": name, "view": vi, "theta": theta, "phi": phi,
                "vtk_ms": round(vtk_ms, 2), "vtk_db": round(vtk_db, 2),
                "best_step": best[0] if best else "", "best_ms": round(best[1], 2) if best else "",
                "best_db": round(best[2], 2) if best else "",
                "ratio": round(vtk_ms / best[1], 3) if best else "",
                "same_step_ms": round(same[1], 2) if same else "",
                "same_step_db": round(same[2], 2) if same else "",
                "same_step_ratio": round(vtk_ms / same[1], 3) if same else "",
                "candidates": ";".join(f"{c[0]}:{c[1]:.1f}ms:{c[2]:.2f}dB" for c in cands),
            }
            rows.append(row)
            print(f"{name:8s} view {vi} ({theta},{phi}): VTK {vtk_ms:.1f} ms {vtk_db:.2f} dB; "
                  f"pofvol {row['best_step']} {row['best_ms']} ms {row['best_db']} dB; "
                  f"ratio {row['ratio']} (same step {row['same_step_ratio']})", flush=True)
    path = os.path.join(out, "equal_error.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)

    def med(xs):
        xs = [x for x in xs if x != ""]
        return f"{statistics.median(xs):.2f} ({min(xs):.2f}-{max(xs):.2f})" if xs else "-"

    for name in a.datasets.split(","):
        rs = [r for r in rows if r["dataset"] == name]
        print(f"{name:8s} equal-error ratio median {med([r['ratio'] for r in rs])}, "
              f"same step {med([r['same_step_ratio'] for r in rs])}")
    print(f"all      equal-error ratio median {med([r['ratio'] for r in rows])} over "
          f"{len(rows)} views, same step {med([r['same_step_ratio'] for r in rows])}")
    unmet = [r for r in rows if r["ratio"] == ""]
    if unmet:
        print(f"{len(unmet)} views where no step met VTK's dB")
    print(f"csv: {path}; load average: {open('/proc/loadavg').read().split()[:3]}")


if __name__ == "__main__":
    main()
