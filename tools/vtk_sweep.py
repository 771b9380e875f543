#!/usr/bin/env python3
"""Add VTK's time-vs-error points to a `pofvol sweep`, so both fronts show in one picture.

`pofvol sweep STORE --tf TF -o DIR` leaves in DIR what this needs to repeat its views:

* sweep.csv  -- pofvol's runs (view, step, cull, threshold, caster, ms, psnr, ...);
* views.csv  -- view, theta, phi (exact: the shortest text that reads back as the f64);
* ref_view{i}.pfm -- the f64 reference image of each view (pofvol render --reference);
* sweep.json -- store, TF, weights k, image size, threads.

For every view and step of the sweep, this renders the same scene with the peer harness's
VTK script (../shared/peers/vtk_render.py: vtkFixedPointVolumeRayCastMapper, the CPU ray
caster behind ParaView and 3D Slicer), times it (median of --frames frames after one
warm-up, as VTK's script reports it), and measures its PSNR against pofvol's reference with
the same formula as `pofvol compare` (RGB, peak 1.0, capped at 999 dB). It writes

* DIR/vtk_sweep.csv -- view, step, ms, psnr, max_abs per VTK run;
* DIR/fronts.svg and DIR/fronts.png -- time per frame (log) against PSNR: pofvol's curves
  (mean over views) and its Pareto front, VTK's curve and its front.

VTK reads raw volumes, so unless --raw is given the store is exported with `pofvol export`
(byte for byte the converted input) and its dims, type and spacing come from
`pofvol info --json`.

Run it with the harness's Python (bash ../shared/peers/setup.sh makes it; matplotlib comes
with its yt install, or `pip install matplotlib` into it):

    ~/.cache/pofvol-peers/bin/python tools/vtk_sweep.py DIR

Without matplotlib it still writes vtk_sweep.csv and says so.
"""

import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PSNR_CAP = 999.0  # as pofvol's image::PSNR_CAP: identical images get a finite number


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="the output folder of `pofvol sweep`")
    ap.add_argument("--peers", default=os.path.join(ROOT, "..", "shared", "peers"),
                    help="the peer harness (default ../shared/peers beside the project)")
    ap.add_argument("--pofvol", default=None,
                    help="the pofvol binary (default target/release/pofvol, else PATH)")
    ap.add_argument("--raw", default=None,
                    help="the raw volume VTK should read (default: export the store)")
    ap.add_argument("--dims", type=int, nargs=3, default=None, metavar=("X", "Y", "Z"))
    ap.add_argument("--dtype", default=None)
    ap.add_argument("--spacing", type=float, nargs=3, default=None)
    ap.add_argument("--frames", type=int, default=3,
                    help="timed VTK frames per run after one warm-up (default 3, as the sweep)")
    ap.add_argument("--threads", type=int, default=None,
                    help="VTK threads (default: the sweep's thread count)")
    ap.add_argument("--steps", default=None,
                    help="comma-separated steps (default: those of the sweep)")
    ap.add_argument("-o", "--out", default=None,
                    help="figure path without extension (default DIR/fronts)")
    return ap.parse_args()


def fail(msg):
    print("vtk_sweep: " + msg, file=sys.stderr)
    sys.exit(2)


def find_pofvol(given):
    if given:
        return given
    for cand in (os.path.join(ROOT, "target", "release", "pofvol"),
                 os.path.join(os.environ.get("CARGO_TARGET_DIR", ""), "release", "pofvol")):
        if os.path.isfile(cand) and os.access(cand, os.X_OK):
            return cand
    found = shutil.which("pofvol")
    if not found:
        fail("no pofvol binary: build it (cargo build --release) or give --pofvol")
    return found


def read_pfm(path):
    """RGB float image, top row first (PFM stores the bottom row first)."""
    with open(path, "rb") as f:
        data = f.read()
    parts = data.split(b"\n", 3)
    if len(parts) < 4 or parts[0] != b"PF":
        fail("%s: not a colour PFM" % path)
    w, h = (int(v) for v in parts[1].split())
    scale = float(parts[2])
    dt = np.dtype("<f4" if scale < 0 else ">f4")
    img = np.frombuffer(parts[3], dtype=dt, count=w * h * 3).reshape(h, w, 3)
    return img[::-1].astype(np.float64)


def compare(a, b):
    """PSNR (peak 1.0, capped) and max abs difference over RGB, as `pofvol compare`."""
    if a.shape != b.shape:
        fail("image sizes differ: %s vs %s" % (a.shape, b.shape))
    d = a - b
    rmse = math.sqrt(float(np.mean(d * d)))
    psnr = PSNR_CAP if rmse == 0 else min(PSNR_CAP, 20 * math.log10(1 / rmse))
    return psnr, float(np.abs(d).max())


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def volume_for_vtk(args, pofvol, meta, work):
    """(raw path, dims, dtype, spacing) of the sweep's store, exporting it if needed."""
    if args.raw:
        if args.spacing is None:
            fail("--raw needs --spacing (the store's, e.g. 1 1 2 for cthead)")
        return args.raw, args.dims, args.dtype, args.spacing
    info = json.loads(subprocess.run([pofvol, "info", meta["store"], "--json"], check=True,
                                     capture_output=True, text=True).stdout)
    dims, dtype, spacing = info["dims"], info["dtype"], info["spacing"]
    raw = os.path.join(work, "volume_%dx%dx%d_%s.raw" % (dims[0], dims[1], dims[2], dtype))
    if not os.path.exists(raw):
        subprocess.run([pofvol, "export", meta["store"], "-o", raw], check=True)
    return raw, dims, dtype, spacing


def run_vtk(args, vol, meta, view, step, work):
    raw, dims, dtype, spacing = vol
    w, h = meta["size"]
    stem = os.path.join(work, "view%d_step%s" % (int(view["view"]), step))
    cmd = [sys.executable, os.path.join(args.peers, "vtk_render.py"),
           "--raw", raw, "--spacing", *map(str, spacing),
           "--tf", meta["tf"], "--k", ",".join(repr(float(k)) for k in meta["k"]),
           "--theta", view["theta"], "--phi", view["phi"], "--ortho",
           "--size", "%dx%d" % (w, h), "--step", str(step), "--frames", str(args.frames),
           "--threads", str(args.threads if args.threads is not None else meta["threads"]),
           "-o", stem + ".png", "--float", stem + ".pfm"]
    if dims is not None:
        cmd += ["--dims", *map(str, dims)]
    if dtype is not None:
        cmd += ["--dtype", dtype]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        fail("VTK failed for view %s step %s:\n%s" % (view["view"], step, p.stderr[-2000:]))
    result = json.loads(p.stdout.strip().splitlines()[-1])
    return result["median_ms"], stem + ".pfm"


def pareto(points):
    """Non-dominated (ms, psnr) points, fastest first: each beats every faster one."""
    front = []
    for ms, db in sorted(points, key=lambda p: (p[0], -p[1])):
        if not front or db > front[-1][1]:
            front.append((ms, db))
    return front


def pofvol_curves(rows):
    """{label: [(step, mean ms, mean psnr)]} over views, in the sweep's order."""
    acc = {}
    for r in rows:
        t = r["threshold"]
        label = "%s T=%s %s" % (r["cull"], t, r["caster"]) if t not in ("", "0") \
            else "%s %s" % (r["cull"], r["caster"])
        acc.setdefault(label, {}).setdefault(float(r["step"]), []).append(
            (float(r["ms"]), float(r["psnr"])))
    return {lab: [(s, np.mean([m for m, _ in v]), np.mean([p for _, p in v]))
                  for s, v in steps.items()] for lab, steps in acc.items()}


def colour(label):
    """The colours of pofvol's own sweep.svg: blues for no culling, greens for POF culling,
    reds for the exact oracle, darker for a higher threshold."""
    cull, rest = label.split(" ", 1)
    if cull == "none":
        rgb = (23, 190, 207) if "scalar" in rest else (31, 119, 180)
    else:
        ramp = {"pof": [(116, 196, 118), (44, 160, 44), (0, 90, 30)],
                "exact": [(253, 174, 107), (255, 127, 14), (200, 30, 30)]}.get(cull)
        if ramp is None:
            return None
        t = float(rest.split()[0][2:]) if rest.startswith("T=") else 0.99
        rgb = ramp[0] if t < 0.925 else ramp[1] if t < 0.975 else ramp[2]
    return tuple(c / 255 for c in rgb)


def plot(out, curves, vtk_curve, title):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker
    except ImportError:
        print("vtk_sweep: matplotlib is not installed in this Python: wrote the CSV only "
              "(pip install matplotlib)", file=sys.stderr)
        return False
    fig, ax = plt.subplots(figsize=(11, 7))
    for lab, pts in curves.items():
        ax.plot([p[1] for p in pts], [p[2] for p in pts], "o-", ms=3, lw=1.2, alpha=0.7,
                color=colour(lab), label="pofvol " + lab)
    pf = pareto([(p[1], p[2]) for pts in curves.values() for p in pts])
    ax.plot([p[0] for p in pf], [p[1] for p in pf], "k--", lw=2.2, label="pofvol Pareto front")
    ax.plot([p[1] for p in vtk_curve], [p[2] for p in vtk_curve], "s-", color="magenta",
            ms=6, lw=1.5, label="VTK FixedPointVolumeRayCast")
    for s, ms, db in vtk_curve:
        ax.annotate("step %g" % s, (ms, db), textcoords="offset points", xytext=(6, -10),
                    fontsize=8, color="magenta")
    vf = pareto([(p[1], p[2]) for p in vtk_curve])
    ax.plot([p[0] for p in vf], [p[1] for p in vf], ":", color="purple", lw=2.5,
            label="VTK Pareto front")
    ax.set_xscale("log")
    # Plain numbers (30, 50, 100), not 3x10^1, on both the decade and the in-between ticks.
    plain = matplotlib.ticker.FuncFormatter(lambda v, _pos: "%g" % v)
    ax.xaxis.set_major_formatter(plain)
    ax.xaxis.set_minor_formatter(plain)
    ax.set_xlabel("time per frame, ms (log scale; median of warm frames, mean over views)")
    ax.set_ylabel("PSNR against pofvol's f64 reference, dB")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    for ext in ("svg", "png"):
        fig.savefig("%s.%s" % (out, ext), dpi=110)
    return True


def main():
    args = parse_args()
    d = args.dir
    for name in ("sweep.csv", "views.csv", "sweep.json"):
        if not os.path.exists(os.path.join(d, name)):
            fail("%s: no %s: is this the output folder of `pofvol sweep`?" % (d, name))
    if not os.path.exists(os.path.join(args.peers, "vtk_render.py")):
        fail("%s: no vtk_render.py (the peer harness; give --peers)" % args.peers)
    with open(os.path.join(d, "sweep.json")) as f:
        meta = json.load(f)
    rows = read_csv(os.path.join(d, "sweep.csv"))
    views = read_csv(os.path.join(d, "views.csv"))
    steps = [float(s) for s in args.steps.split(",")] if args.steps else meta["steps"]
    work = os.path.join(d, "vtk")
    os.makedirs(work, exist_ok=True)
    pofvol = find_pofvol(args.pofvol)
    vol = volume_for_vtk(args, pofvol, meta, work)

    out_rows = []
    for v in views:
        ref = read_pfm(os.path.join(d, "ref_view%s.pfm" % v["view"]))
        for s in steps:
            ms, pfm = run_vtk(args, vol, meta, v, s, work)
            psnr, max_abs = compare(read_pfm(pfm), ref)
            out_rows.append({"view": v["view"], "step": s, "ms": ms,
                             "psnr": round(psnr, 3), "max_abs": round(max_abs, 6)})
            print("view %s step %g: VTK %.1f ms, %.2f dB" % (v["view"], s, ms, psnr),
                  file=sys.stderr)
    tmp = os.path.join(d, ".vtk_sweep.csv.tmp")
    with open(tmp, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=["view", "step", "ms", "psnr", "max_abs"])
        wr.writeheader()
        wr.writerows(out_rows)
    os.replace(tmp, os.path.join(d, "vtk_sweep.csv"))

    vtk_curve = []
    for s in steps:
        of = [r for r in out_rows if r["step"] == s]
        vtk_curve.append((s, float(np.mean([r["ms"] for r in of])),
                          float(np.mean([r["psnr"] for r in of]))))
    out = args.out or os.path.join(d, "fronts")
    w, h = meta["size"]
    title = "%s: pofvol vs VTK, %dx%d, mean of %d views" % (
        os.path.basename(meta["store"]), w, h, len(views))
    if plot(out, pofvol_curves(rows), vtk_curve, title):
        print("%s.svg, %s.png; VTK points in %s" % (out, out, os.path.join(d, "vtk_sweep.csv")))


if __name__ == "__main__":
    main()
