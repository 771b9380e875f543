#!/usr/bin/env python3
"""Time against error of `--lod-tolerance`: the phantom at 256² (at (60°, 30°) and
at the sweep's first seeded view), CThead at 128² and 64².

For each scene, renders the f64 reference once (`render --reference`), then each setting of
SETTINGS with `--frames F` warm frames after the first, and measures it against the
reference (`pofvol compare --json`). Prints one markdown row per (scene, setting): the level
histogram of the frame (`level_bricks`), bricks cast, the warm median and its ratio to lod 0,
MB read by the first frame (stats) and the PSNR.

    tools/lod_tolerance.py --bin target/release/pofvol --out /tmp/lodtol [--frames 4]
        [--cull none] [--scenes phantom,phantom_seed,cthead,cthead64]

Stores are made in OUT the first time (`synth --dims 512 512 1728`, `convert` of CThead with
spacing 1 1 2). One run, settings in sequence: on a shared machine, read the ratios.
"""
import argparse
import json
import os
import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SHARED = os.path.join(ROOT, "..", "shared")
TF = os.path.join(SHARED, "peers", "tf", "cthead.json")

PHANTOM = ("phantom", ["synth", "--dims", "512", "512", "1728"])
CTHEAD = ("cthead", ["convert", os.path.join(SHARED, "data", "cthead_256x256x113_uint16.raw"),
                     "--spacing", "1", "1", "2"])
# name: ((its store's name, how to make it), size, theta, phi)
SCENES = {
    "phantom": (PHANTOM, "256x256", 60, 30),
    # `sweep`'s first view with its default seed 1 (`sweep::views(1, 1)`).
    "phantom_seed": (PHANTOM, "256x256", 82.35, 268.48),
    "cthead": (CTHEAD, "128x128", 90, -90),
    # Where auto leaves level 0 on CThead (a level-1 voxel is 4 units, a pixel 6.6).
    "cthead64": (CTHEAD, "64x64", 90, -90),
}

# label: extra render flags
SETTINGS = [
    ("lod 0", ["--lod", "0"]),
    ("auto", []),
    ("auto, --lod-pixels 0.5", ["--lod-pixels", "0.5"]),
    ("auto, E 0.2", ["--lod-tolerance", "0.2"]),
    ("auto, E 0.1", ["--lod-tolerance", "0.1"]),
    ("auto, E 0.05", ["--lod-tolerance", "0.05"]),
]


def run(cmd):
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "pofvol"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument("--cull", default="none")
    ap.add_argument("--scenes", default="phantom,phantom_seed,cthead,cthead64")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    print("| scene | setting | level_bricks | bricks cast | warm ms | × lod 0 | MB read | PSNR dB |")
    print("|---|---|---|---|---|---|---|---|")
    for name in a.scenes.split(","):
        (store_name, make), size, theta, phi = SCENES[name]
        store = os.path.join(a.out, store_name + ".pvb")
        if not os.path.exists(store):
            run([a.bin] + make + ["-o", store])
        view = ["--tf", TF, "--size", size, "--theta", str(theta), "--phi", str(phi), "-q"]
        ref = os.path.join(a.out, name + "_ref.pfm")
        if not os.path.exists(ref):
            run([a.bin, "render", store] + view + ["--reference", "-o", ref])
        base = None
        for label, flags in SETTINGS:
            tag = os.path.join(a.out, name + "_" + label.replace(" ", "").replace(",", "_"))
            run([a.bin, "render", store] + view + ["--cull", a.cull, "--frames", str(a.frames),
                 "-o", tag + ".pfm", "--stats", tag + ".json"] + flags)
            s = json.load(open(tag + ".json"))
            c = json.loads(subprocess.run([a.bin, "compare", ref, tag + ".pfm", "--json"],
                                          check=True, capture_output=True, text=True).stdout)
            ms = s["ms_median"]
            base = base or ms
            levels = s["level_bricks"]
            while len(levels) > 1 and levels[-1] == 0:
                levels = levels[:-1]
            print(f"| {name} | {label} | {levels} | {s['bricks_cast']} | {ms:.0f} | "
                  f"{ms / base:.2f} | {s['bytes_read'] / 1e6:.1f} | {c['psnr']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
