#!/usr/bin/env python3
"""CPU time of the pre-integrated caster against post, variants alternated, under the sharp TF.

Each round runs every variant once, in turn: one process, `render --frames N` of one CThead
view (the sharp TF of tools/sharp_tf_psnr.py, --cull none --lod 0, as that tool), and takes
its user + system CPU time (on a loaded host steadier than wall time; it includes the first
frame and set-up, the same for every variant) and the stats' warm ms_median. A variant is
NAME=BINARY,CLASSIFY,STEP. Prints per variant the minimum and median over rounds, and each
median over the last variant's (the post reference, by convention).

    tools/pre_cost_ab.py --out /tmp/pre_ab --rounds 5 \\
        main=/tmp/pofvol-main,pre,1 new=target/release/pofvol,pre,1 \\
        post=target/release/pofvol,post,0.25
"""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import sharp_tf_psnr  # noqa: E402  (its TF, views and CThead path)


def cpu_of(cmd):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run(cmd, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("variants", nargs="+", help="NAME=BINARY,CLASSIFY,STEP")
    ap.add_argument("--out", required=True, help="scratch directory (store, TF, images)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--size", default="256x256")
    ap.add_argument("--view", type=int, default=0, help="which of the tool's seeded views")
    ap.add_argument("--threads", type=int, default=0,
                    help="render threads (0: the binary's default); with 1 the CPU column "
                         "is steadier on a loaded host")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    variants = []
    for v in a.variants:
        name, rest = v.split("=", 1)
        binary, classify, step = rest.split(",")
        variants.append((name, binary, classify, step))
    store = os.path.join(a.out, "cthead_apron2.store")
    if not os.path.exists(store):
        subprocess.run([variants[0][1], "convert", sharp_tf_psnr.RAW, "-o", store, "--spacing",
                        "1", "1", "2", "--apron", "2"], check=True, capture_output=True)
    tf = os.path.join(a.out, "sharp.json")
    with open(tf, "w") as f:
        json.dump(sharp_tf_psnr.SHARP_TF, f)
    theta, phi = sharp_tf_psnr.views(a.view + 1, 1)[a.view]
    cpu = {v[0]: [] for v in variants}
    ms = {v[0]: [] for v in variants}
    stats = os.path.join(a.out, "stats.json")
    for r in range(a.rounds):
        for name, binary, classify, step in variants:
            cmd = [binary, "render", store, "--tf", tf, "--theta", str(theta), "--phi", str(phi),
                   "--size", a.size, "-q", "--frames", str(a.frames), "--cull", "none",
                   "--lod", "0", "--classify", classify, "--step", step,
                   "-o", os.path.join(a.out, f"{name}.pfm"), "--stats", stats]
            if a.threads:
                cmd += ["--threads", str(a.threads)]
            c = cpu_of(cmd)
            with open(stats) as f:
                s = json.load(f)
            cpu[name].append(c)
            ms[name].append(s["ms_median"])
            print(f"round {r} {name}: cpu {c:.3f} s, warm {s['ms_median']:.1f} ms, "
                  f"samples {s['samples']}", flush=True)
    ref = variants[-1][0]
    print("| variant | cpu min s | cpu median s | / last | warm ms median | / last |")
    print("|---|---|---|---|---|---|")
    for name, *_ in variants:
        c, m = statistics.median(cpu[name]), statistics.median(ms[name])
        print(f"| {name} | {min(cpu[name]):.3f} | {c:.3f} | "
              f"{c / statistics.median(cpu[ref]):.2f} | {m:.1f} | "
              f"{m / statistics.median(ms[ref]):.2f} |")


if __name__ == "__main__":
    main()
