#!/usr/bin/env python3
"""How close each level of detail comes to what the screen can show: PSNR against the
4x4-supersampled full-resolution f64 reference (`render --reference --supersample 4`), with
bytes read and warm time against `--lod 0`.

For each scene and view, renders the supersampled reference once, then each setting of
SETTINGS at one ray per pixel (`--frames F` warm frames after the first) and measures it
against that reference (`pofvol compare --json`). Level 0 at one ray per pixel is the
aliased image; `lod 0, 4x4` (level 0 supersampled by the fast caster) shows what the
caster itself reaches with 16 rays per pixel. Prints one markdown row per (scene, view,
setting): the levels drawn (`level_bricks`), auto's error estimate (`lod_error`), MB read by the first frame (stats), its ratio
to lod 0, the warm median and its ratio, and the PSNR; then each setting's mean PSNR and
mean gain over lod 0 per scene.

    tools/lod_fidelity.py --bin target/release/pofvol --out /tmp/lodfid [--frames 4]
        [--tolerances 0.01,0.05]
        [--scenes cthead64,cthead128,headsq64,headsq128,phantom128,phantom256,chest64,chest128]
        [--views 4]
        [--supersample 4]
        [--shade] [--settings "lod 0,lod 1,lod 2,auto"]

`--shade` lights every image and the reference (`render --shade`), on stores converted with
`--apron 2` (central-difference gradients at level 0), so use an OUT of its own; `--settings`
runs only the named rows of SETTINGS (the first named is the ratios' base).

Stores are made in OUT the first time (CThead converted with spacing 1 1 2 and `--levels
auto`; VTK's headsq MRI head (the raw file, spacing 3.2 3.2 1.5, tf/headsq.json); the phantom by `synth --dims 512 512 1728 --levels auto`; the LIDC chest with spacing
1.41 1.41 2.5 and tf/chest.json). CThead and the phantom use ../shared/peers/tf/cthead.json. Settings run in sequence
on a machine shared with other work: read the time ratios as one run's.
"""
import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SHARED = os.path.join(ROOT, "..", "shared")
TF = os.path.join(SHARED, "peers", "tf", "cthead.json")

CTHEAD = ("cthead", ["convert", os.path.join(SHARED, "data", "cthead_256x256x113_uint16.raw"),
                     "--spacing", "1", "1", "2", "--levels", "auto"])
PHANTOM = ("phantom", ["synth", "--dims", "512", "512", "1728", "--levels", "auto"])
CHEST = ("chest", ["convert", os.path.join(SHARED, "data", "lidc_chest_256x256x133_uint8.raw.gz"),
                   "--spacing", "1.41", "1.41", "2.5", "--levels", "auto"])
CHEST_TF = os.path.join(ROOT, "tf", "chest.json")
# The MRI head: VTK's headsq (64x64x93, 3.2 x 3.2 x 1.5 mm).
HEADSQ = ("headsq", ["convert", os.path.join(SHARED, "data", "headsq_64x64x93_uint16.raw"),
                     "--dims", "64", "64", "93", "--dtype", "u16",
                     "--spacing", "3.2", "3.2", "1.5", "--levels", "auto"])
HEADSQ_TF = os.path.join(ROOT, "tf", "headsq.json")

# The four views of every scene: the (60°, 30°) first, then three spread around.
VIEWS = [(60, 30), (90, -90), (75, 250), (120, 160)]

# name: (its store's name and how to make it, size, TF)
SCENES = {
    "cthead64": (CTHEAD, "64x64", TF),
    "cthead128": (CTHEAD, "128x128", TF),
    "headsq64": (HEADSQ, "64x64", HEADSQ_TF),
    "headsq128": (HEADSQ, "128x128", HEADSQ_TF),
    "phantom128": (PHANTOM, "128x128", TF),
    "phantom256": (PHANTOM, "256x256", TF),
    "chest64": (CHEST, "64x64", CHEST_TF),
    "chest128": (CHEST, "128x128", CHEST_TF),
}

# label: extra render flags (one ray per pixel unless said). `auto` is the error-bounded
# rule at its default tolerance; `auto, E 1` bounds nothing (every estimate is ≤ 1), the
# pixel cut alone, as auto was before the bound; `values` draws coarse levels from the
# means of their values instead of the classified levels.
SETTINGS = [
    ("lod 0", ["--lod", "0"]),
    ("lod 1", ["--lod", "1"]),
    ("lod 2", ["--lod", "2"]),
    ("auto", ["--lod", "auto"]),
    ("auto, E 1", ["--lod", "auto", "--lod-tolerance", "1"]),
    ("auto, values", ["--lod", "auto", "--value-levels"]),
    ("auto, values, E 1", ["--lod", "auto", "--value-levels", "--lod-tolerance", "1"]),
    ("lod 0, 4x4", ["--lod", "0", "--supersample", "4"]),
]


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}")
    return r.stdout


def psnr(bin_, a, b):
    return json.loads(run([bin_, "compare", "--json", a, b]))["psnr"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "pofvol"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument("--views", type=int, default=len(VIEWS))
    ap.add_argument("--supersample", type=int, default=4)
    ap.add_argument("--scenes",
                    default="cthead64,cthead128,headsq64,headsq128,phantom128,phantom256")
    ap.add_argument("--pof-views", default="8x8")
    ap.add_argument("--tolerances", default="",
                    help="comma-separated --lod-tolerance values, each an `auto, E x` row")
    ap.add_argument("--shade", action="store_true")
    ap.add_argument("--settings", default="")
    a = ap.parse_args()
    settings = SETTINGS + [(f"auto, E {t}", ["--lod", "auto", "--lod-tolerance", t])
                           for t in a.tolerances.split(",") if t]
    if a.settings:
        by = dict(settings)
        settings = [(label, by[label]) for label in a.settings.split(",")]
    os.makedirs(a.out, exist_ok=True)
    print(f"Against the {a.supersample}x{a.supersample}-supersampled f64 reference.\n")
    print("| scene | view | setting | level_bricks | lod_error | MB read | × lod 0 | warm ms "
          "| × lod 0 | PSNR dB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    means = {}
    for name in a.scenes.split(","):
        (store_name, make), size, tf = SCENES[name]
        store = os.path.join(a.out, store_name + ".pvb")
        if not os.path.exists(store):
            run([a.bin] + make + ["-o", store] + (["--apron", "2"] if a.shade else []))
        # POFs (few views: they change culling, not the image) and the classified levels.
        stamp = os.path.join(a.out, f"{store_name}.{os.path.basename(tf)}.pof-done")
        if not os.path.exists(stamp):
            out = run([a.bin, "pof", store, "--tf", tf, "--views", a.pof_views, "--json"])
            open(stamp, "w").write(out)
        for theta, phi in VIEWS[: a.views]:
            view = ["--tf", tf, "--size", size, "--theta", str(theta), "--phi", str(phi), "-q"]
            view += ["--shade"] if a.shade else []
            tag0 = os.path.join(a.out, f"{name}_{theta}_{phi}")
            ref = f"{tag0}_ref{a.supersample}.pfm"
            if not os.path.exists(ref):
                run([a.bin, "render", store] + view
                    + ["--reference", "--supersample", str(a.supersample), "-o", ref])
            base = None
            for label, flags in settings:
                tag = tag0 + "_" + label.replace(" ", "").replace(",", "_")
                run([a.bin, "render", store] + view + ["--frames", str(a.frames), "-o",
                     tag + ".pfm", "--stats", tag + ".json"] + flags)
                s = json.load(open(tag + ".json"))
                mb = s.get("bytes_read", 0) / 1e6
                ms = s.get("ms_median", s["ms_total"])
                db = psnr(a.bin, tag + ".pfm", ref)
                if base is None:
                    base = (mb, ms, db)
                means.setdefault((name, label), []).append((db, db - base[2], mb / base[0]))
                print(f"| {name} | ({theta}, {phi}) | {label} | {s.get('level_bricks')} | "
                      f"{s.get('lod_error', 0):.3f} | "
                      f"{mb:.2f} | {mb / base[0]:.2f} | {ms:.1f} | {ms / base[1]:.2f} | {db:.2f} |",
                      flush=True)
    print("\n| scene | setting | mean PSNR dB | mean gain over lod 0, dB | mean bytes × lod 0 |")
    print("|---|---|---|---|---|")
    for (name, label), v in means.items():
        n = len(v)
        print(f"| {name} | {label} | {sum(x[0] for x in v) / n:.2f} | "
              f"{sum(x[1] for x in v) / n:+.2f} | {sum(x[2] for x in v) / n:.2f} |")


if __name__ == "__main__":
    main()
