#!/usr/bin/env python3
"""Which per-coarse-voxel statistic keeps the image: an experiment on CThead (pure Python,
no renderer), to choose what classified coarse levels should store.

Rays run along +y through voxel columns, orthographic, one world unit per voxel along y
(CThead's y spacing), emission-absorption front to back over black, with the peers' TF
(`tf/cthead.json`: skin and bone bases). A pixel of level L covers f = 2^L voxel columns in
x and in z (one coarse voxel's footprint); "what the screen can show" is the mean of the
f×f columns' composited RGBA (f² rays per pixel at full resolution). Each candidate traces
one ray per pixel through the coarse voxels (f×f×f level-0 voxels each, one sample of
length f per coarse voxel):

* `level 0, 1 ray`: the full-resolution ray at the pixel centre (x, z bilinear between the
  centre columns, every y voxel): the aliased image;
* `value mean`: the 2×2×2 means of the values, classified afterwards (today's pyramid);
* `mean extinction`: per basis the mean of σᵢ over the footprint, colour extinction-weighted
  (linear in the weights k: exact under re-weighting);
* `mean opacity`: the mean over the footprint of 1 − exp(−σ·f) (σ at the frame's weights,
  so not exact under re-weighting), as an extinction −ln(1 − ᾱ)/f;
* `mean transmittance along y`: the mean over the footprint's f×f columns of the
  transmittance through the coarse voxel along the view axis (view-dependent; what a
  perfect per-voxel statistic could reach, missing only correlations between voxels).

Prints PSNR (RGB, as `pofvol compare`) against the footprint average per level and weights.

    tools/coarse_statistic_fidelity.py [--data ../shared/data/cthead_256x256x113_uint16.raw]
"""
import argparse
import array
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.path.join(HERE, "..", "..", "shared")
DIMS = (256, 256, 113)

# (opacity points per unit length, colour): tf/cthead.json.
BASES = [
    ([(900, 0.0), (1000, 0.05), (1200, 0.05), (1300, 0.0)], (0.9, 0.6, 0.5)),
    ([(1400, 0.0), (2000, 0.8), (3272, 0.8)], (1.0, 1.0, 0.95)),
]


def opacity(points, v):
    if v <= points[0][0] or v >= points[-1][0]:
        return 0.0 if v != points[-1][0] else points[-1][1]
    for (x0, a0), (x1, a1) in zip(points, points[1:]):
        if x0 <= v <= x1:
            return a0 + (a1 - a0) * (v - x0) / (x1 - x0)
    return 0.0


def sigma_of(v):
    return [-math.log(1.0 - opacity(p, v)) for p, _ in BASES]


def emit(sig, col, length, acc):
    """Composites one segment of per-basis extinctions `sig` (weights applied) and
    extinction-weighted colour `col` (Σ kσc) of `length` into acc = [r, g, b, t]."""
    s = sum(sig)
    if s <= 0.0:
        return
    a = 1.0 - math.exp(-s * length)
    w = acc[3] * a / s
    for c in range(3):
        acc[c] += w * col[c]
    acc[3] *= 1.0 - a


def psnr(img, ref):
    se = sum((p[c] - q[c]) ** 2 for p, q in zip(img, ref) for c in range(3))
    rmse = math.sqrt(se / (3 * len(img)))
    return 99.0 if rmse == 0 else 20 * math.log10(1.0 / rmse)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(SHARED, "data",
                                                   "cthead_256x256x113_uint16.raw"))
    ap.add_argument("--levels", default="1,2")
    ap.add_argument("--k", default="1,1;1,4;4,1;0.2,1")
    a = ap.parse_args()
    vol = array.array("H")
    with open(a.data, "rb") as f:
        vol.frombytes(f.read())
    X, Y, Z = DIMS
    lut = {v: sigma_of(v) for v in set(vol)}
    sig = [lut[v] for v in vol]
    at = lambda x, y, z: x + X * (y + Y * z)
    cols = [c for _, c in BASES]
    for kstr in a.k.split(";"):
        k = [float(w) for w in kstr.split(",")]

        def weighted(s):
            return [k[i] * s[i] for i in range(len(s))]

        def colour(ws):
            return [sum(ws[i] * cols[i][c] for i in range(len(ws))) for c in range(3)]

        # Every full-resolution column, composited once per weights.
        column = {}
        for z in range(Z):
            for x in range(X):
                acc = [0.0, 0.0, 0.0, 1.0]
                for y in range(Y):
                    s = sig[at(x, y, z)]
                    if s[0] > 0.0 or s[1] > 0.0:
                        ws = weighted(s)
                        emit(ws, colour(ws), 1.0, acc)
                column[x, z] = acc
        for level in [int(l) for l in a.levels.split(",")]:
            f = 1 << level
            px, pz = X // f, Z // f
            imgs = {n: [] for n in ("level 0, 1 ray", "value mean", "mean extinction",
                                    "mean opacity", "mean transmittance along y")}
            truth = []
            for bz in range(pz):
                for bx in range(px):
                    # The footprint average: f×f full-resolution rays.
                    avg = [0.0] * 4
                    for dz in range(f):
                        for dx in range(f):
                            acc = column[bx * f + dx, bz * f + dz]
                            for c in range(4):
                                avg[c] += acc[c] / (f * f)
                    truth.append(avg)
                    # One ray at the pixel centre, full resolution: bilinear in x, z.
                    cx = [bx * f + f // 2 - 1, bx * f + f // 2] if f > 1 else [bx]
                    cz = [bz * f + f // 2 - 1, bz * f + f // 2] if f > 1 else [bz]
                    acc = [0.0, 0.0, 0.0, 1.0]
                    for y in range(Y):
                        v = sum(vol[at(x, y, z)] for x in cx for z in cz) / (len(cx) * len(cz))
                        ws = weighted(sigma_of(v))
                        emit(ws, colour(ws), 1.0, acc)
                    imgs["level 0, 1 ray"].append(acc)
                    accs = {n: [0.0, 0.0, 0.0, 1.0] for n in imgs if n != "level 0, 1 ray"}
                    for by in range(Y // f):
                        vals, sums, opac, trans = 0.0, [0.0] * len(BASES), 0.0, 0.0
                        n = f * f * f
                        for dz in range(f):
                            for dx in range(f):
                                depth = 0.0
                                for dy in range(f):
                                    i = at(bx * f + dx, by * f + dy, bz * f + dz)
                                    vals += vol[i]
                                    s = sig[i]
                                    if s[0] == 0.0 and s[1] == 0.0:
                                        continue
                                    ws = weighted(s)
                                    for b in range(len(BASES)):
                                        sums[b] += ws[b] / n
                                    opac += (1.0 - math.exp(-sum(ws) * f)) / n
                                    depth += sum(ws)
                                trans += math.exp(-depth) / (f * f)
                        ws = weighted(sigma_of(vals / n))
                        emit(ws, colour(ws), f, accs["value mean"])
                        emit(sums, colour(sums), f, accs["mean extinction"])
                        # Opacity- and transmittance-based: the extinction they stand for,
                        # split over the bases as the mean extinctions are.
                        tot = sum(sums)
                        for name, t in (("mean opacity", 1.0 - opac),
                                        ("mean transmittance along y", trans)):
                            if tot > 0.0 and t < 1.0:
                                eff = -math.log(max(t, 1e-300)) / f
                                ws = [s * eff / tot for s in sums]
                                emit(ws, colour(ws), f, accs[name])
                    for name, acc in accs.items():
                        imgs[name].append(acc)
            for name, img in imgs.items():
                print(f"k {kstr}  level {level}  {name:28s} {psnr(img, truth):6.2f} dB",
                      flush=True)


if __name__ == "__main__":
    main()
