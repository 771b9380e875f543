#!/usr/bin/env python3
"""First-sample jitter on the demo's hero image: PSNR against the f64 reference (step 1/16)
and how strong the rings on the forehead are, with and without `render --jitter`, at a few
steps; plus the bit checks (two runs, scalar and simd8 against the default SIMD width, 1
and 2 threads).

    python3 tools/first_sample_jitter.py [DIR] [--bin target/release/pofvol]

DIR (default a temporary folder) receives the demo's store and the images. The forehead is
the box x 0.34–0.66, y 0.29–0.53 of the 512² image (the demo's camera is fixed). "rings" is
the RMS, in that box, of the luminance error against the reference after a 5×5 box blur:
structured error (bands a few pixels wide) survives the blur, fine noise mostly averages
out; "noise" is the RMS of what the blur removed. Pure Python (no numpy).
"""
import os
import struct
import subprocess
import sys
import tempfile

args = sys.argv[1:]
binary = os.path.join(os.path.dirname(__file__), "..", "target", "release", "pofvol")
if "--bin" in args:
    i = args.index("--bin")
    binary = args[i + 1]
    del args[i : i + 2]
out = args[0] if args else tempfile.mkdtemp(prefix="jitter-")
os.makedirs(out, exist_ok=True)


def run(*a):
    subprocess.run([binary, *a], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def read_pfm(path):
    with open(path, "rb") as f:
        data = f.read()
    parts = data.split(b"\n", 3)
    w, h = map(int, parts[1].split())
    floats = struct.unpack("<%df" % (w * h * 3), parts[3][: w * h * 12])
    # Bottom row first in the file: flip to top-down rows.
    rows = [floats[(h - 1 - y) * w * 3 : (h - y) * w * 3] for y in range(h)]
    return w, h, rows


def luminance(rows, w):
    return [[0.2126 * r[3 * x] + 0.7152 * r[3 * x + 1] + 0.0722 * r[3 * x + 2] for x in range(w)] for r in rows]


def psnr(a, b):
    n, s = 0, 0.0
    for ra, rb in zip(a, b):
        for p, q in zip(ra, rb):
            s += (p - q) ** 2
            n += 1
    import math

    return float("inf") if s == 0 else 10 * math.log10(n / s)


def rings(img, ref, w, h):
    la, lb = luminance(img, w), luminance(ref, w)
    x0, x1, y0, y1 = int(0.34 * w), int(0.66 * w), int(0.29 * h), int(0.53 * h)
    e = [[la[y][x] - lb[y][x] for x in range(w)] for y in range(h)]
    (sr, sn, n) = (0.0, 0.0, 0)
    for y in range(y0, y1):
        for x in range(x0, x1):
            blur = sum(e[y + dy][x + dx] for dy in range(-2, 3) for dx in range(-2, 3)) / 25
            sr += blur * blur
            sn += (e[y][x] - blur) ** 2
            n += 1
    return (sr / n) ** 0.5, (sn / n) ** 0.5


demo = os.path.join(out, "demo.png")
if not os.path.exists(os.path.join(out, "demo.store")):
    run("demo", "-o", demo)
store, tf = os.path.join(out, "demo.store"), os.path.join(out, "demo-tf.json")
# The demo's own render settings.
scene = [store, "--tf", tf, "--k", "4,4", "--theta", "90", "--phi", "-90", "--shade", "-q"]
ref = os.path.join(out, "ref.pfm")
run("render", *scene, "--reference", "-o", ref)
w, h, ref_rows = read_pfm(ref)
print("step  jitter  psnr_dB  forehead_rings  forehead_noise")
for step in ["0.25", "0.5", "1"]:
    for jitter in [False, True]:
        p = os.path.join(out, "s%s%s.pfm" % (step, "j" if jitter else ""))
        run("render", *scene, "--cull", "pof", "--step", step, *(["--jitter"] if jitter else []), "-o", p)
        _, _, rows = read_pfm(p)
        r, n = rings(rows, ref_rows, w, h)
        print("%-5s %-7s %7.2f  %14.5f  %14.5f" % (step, "on" if jitter else "off", psnr(rows, ref_rows), r, n))


def bits(*extra):
    p = os.path.join(out, "bits.pfm")
    run("render", *scene, "--cull", "pof", "--step", "1", "--jitter", *extra, "-o", p)
    with open(p, "rb") as f:
        return f.read()


base = bits()
checks = {
    "a second run": bits(),
    "--caster scalar": bits("--caster", "scalar"),
    "--threads 1": bits("--threads", "1"),
    "--threads 2": bits("--threads", "2"),
    "--caster simd8": bits("--caster", "simd8"),
}
for name, b in checks.items():
    print("jitter, step 1: %-16s %s" % (name, "same bits" if b == base else "DIFFERENT"))
