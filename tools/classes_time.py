#!/usr/bin/env python3
"""The classified levels' precompute against the POFs' on one store: runs `pofvol pof STORE
--tf TF --json` (the command the README names, default views unless --views) once and prints
the POF seconds (every level), the classified levels' seconds, their ratio and the command's
peak resident memory. With --synth DIMS the store is made first (`pofvol synth --dims DIMS
--levels auto`, in OUT) and deleted after unless --keep.

    tools/classes_time.py --bin target/release/pofvol --out /tmp/ct \
        --synth 512,512,1728 --tf tf/phantom.json [--views 36x36] [--keep]
    tools/classes_time.py --bin target/release/pofvol --out /tmp/ct --store S.pvb --tf TF
"""
import argparse
import json
import os
import shutil
import subprocess
import sys


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr}")
    return r.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/pofvol")
    ap.add_argument("--out", required=True)
    ap.add_argument("--store")
    ap.add_argument("--synth", help="X,Y,Z of a phantom to make")
    ap.add_argument("--tf", required=True)
    ap.add_argument("--views", help="pof --views (default: pof's own)")
    ap.add_argument("--keep", action="store_true")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    work = os.path.join(a.out, "classes_time")
    os.makedirs(work, exist_ok=True)
    if a.synth:
        store = os.path.join(work, "phantom.pvb")
        if not os.path.exists(store):
            run([a.bin, "synth", "--dims"] + a.synth.split(",") + ["--levels", "auto", "-o", store])
    else:
        # A copy's side files are written beside the copy, never beside the original.
        store = os.path.join(work, os.path.basename(a.store))
        shutil.copyfile(a.store, store)
    cmd = [a.bin, "pof", store, "--tf", a.tf, "--json"] + (["--views", a.views] if a.views else [])
    # The pof process's own peak memory (wait4 on it alone, not every child so far).
    with open(os.path.join(work, "pof.json"), "w+") as out:
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(p.pid, 0)
        if status != 0:
            sys.exit(f"failed: {' '.join(cmd)}\n{p.stderr.read().decode()}")
        out.seek(0)
        s = json.load(out)
    rss = usage.ru_maxrss / 1024
    pofs = sum(l["seconds"] for l in s["levels"])
    c = s["classes"]
    print(f"{' '.join(cmd)}")
    print(f"POFs: {pofs:.1f} s ({len(s['levels'])} levels, {s['views']} views); classified levels: "
          f"{c['seconds']:.1f} s, {c['bricks']} coarse bricks, {c['bytes']} bytes; "
          f"ratio {c['seconds'] / pofs:.2f}; peak RSS {rss:.0f} MB")
    if not a.keep:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
