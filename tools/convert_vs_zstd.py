#!/usr/bin/env python3
"""Converter throughput against `zstd -T<cores> -3` on the same input, alternated, cold cache.

Issue 23's measure. Makes (once, in --work) a u16 phantom raw file with `pofvol synth`, and
beside it the same voxels as raw.gz (gzip -1), an attached NRRD and a NIfTI-1 file. Then, for
--rounds rounds and each format in turn: drop the page cache, run the baseline (`zstd -T<n>
-3` on the file; for raw.gz `gzip -dc | zstd`, as the issue says), drop the page cache, run
`pofvol convert` inside a memory cgroup of --mem-mb (cgroup v1 or v2), once per --levels
setting. Both write their output into --work, so both pay for writing.

Prints one line per run, and per format and levels setting the median wall time, voxel
throughput (MB/s of voxels, 10^6 bytes), CPU seconds, peak RSS, and the ratio
zstd_time / convert_time (>= 0.8 is the issue's goal). Needs root (drop_caches, cgroups).

    sudo tools/convert_vs_zstd.py --pofvol target/release/pofvol --dims 1024 1024 1024 \\
        --rounds 2 --formats raw,raw.gz,nrrd,nii --levels 0,auto
"""
import argparse
import os
import shutil
import statistics
import struct
import subprocess
import sys
import time

import benchlib


def timed(cmd, cg=None, shell=False):
    """Wall seconds, CPU seconds (user + sys) and peak RSS (MB) of one command."""
    def enter():
        with open(os.path.join(cg, "cgroup.procs"), "w") as f:
            f.write(str(os.getpid()))

    t0 = time.monotonic()
    p = subprocess.Popen(cmd, shell=shell, preexec_fn=enter if cg else None,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.monotonic() - t0
    err = p.stderr.read().decode()
    p.stderr.close()
    if status != 0:
        sys.exit(f"{cmd if shell else cmd[0]} failed ({status}): {err.strip()}")
    # A shell pipeline's children are counted by RUSAGE_CHILDREN of the shell, which wait4
    # reports for the shell itself once it has reaped them.
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def nifti_header(dims):
    """A NIfTI-1 single-file header (348 bytes + 4 of extension flag) for u16 data."""
    h = bytearray(352)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, 3, dims[0], dims[1], dims[2], 1, 1, 1, 1)
    struct.pack_into("<hh", h, 70, 512, 16)  # datatype NIFTI_TYPE_UINT16, bitpix
    struct.pack_into("<8f", h, 76, 1, 1, 1, 1, 1, 1, 1, 1)  # pixdim
    struct.pack_into("<f", h, 108, 352.0)  # vox_offset
    struct.pack_into("<f", h, 112, 1.0)  # scl_slope
    h[344:348] = b"n+1\0"
    return bytes(h)


def copy_after(header, src, dst):
    with open(dst + ".tmp", "wb") as out, open(src, "rb") as inp:
        out.write(header)
        shutil.copyfileobj(inp, out, 16 << 20)
    os.rename(dst + ".tmp", dst)


def prepare(a):
    x, y, z = a.dims
    os.makedirs(a.work, exist_ok=True)
    raw = os.path.join(a.work, f"phantom_{x}x{y}x{z}_uint16.raw")
    files = {"raw": raw}
    if not os.path.exists(raw):
        print(f"synth {raw}", flush=True)
        subprocess.run([a.pofvol, "synth", "-o", raw, "--dims", str(x), str(y), str(z)],
                       check=True)
    if "raw.gz" in a.formats:
        gz = raw + ".gz"
        if not os.path.exists(gz):
            print(f"gzip -1 {gz}", flush=True)
            subprocess.run(f"gzip -1 -c {raw} > {gz}.tmp && mv {gz}.tmp {gz}", shell=True,
                           check=True)
        files["raw.gz"] = gz
    if "nrrd" in a.formats:
        nrrd = os.path.join(a.work, "phantom.nrrd")
        if not os.path.exists(nrrd):
            hdr = (f"NRRD0004\ntype: uint16\ndimension: 3\nsizes: {x} {y} {z}\n"
                   "spacings: 1 1 1\nendian: little\nencoding: raw\n\n").encode()
            copy_after(hdr, raw, nrrd)
        files["nrrd"] = nrrd
    if "nii" in a.formats:
        nii = os.path.join(a.work, "phantom.nii")
        if not os.path.exists(nii):
            copy_after(nifti_header(a.dims), raw, nii)
        files["nii"] = nii
    return files


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pofvol", default="target/release/pofvol")
    ap.add_argument("--work", default="/tmp/convert_vs_zstd")
    ap.add_argument("--dims", type=int, nargs=3, default=[1024, 1024, 1024])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--formats", default="raw,raw.gz,nrrd,nii")
    ap.add_argument("--levels", default="0,auto", help="pofvol --levels settings to run")
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--mem-mb", type=int, default=384)
    a = ap.parse_args()
    a.formats = a.formats.split(",")
    files = prepare(a)
    voxel_bytes = a.dims[0] * a.dims[1] * a.dims[2] * 2
    cg = benchlib.cgroup(a.mem_mb, "convert")
    zst = os.path.join(a.work, "out.zst")
    store = os.path.join(a.work, "out.store")
    results = {}
    for r in range(a.rounds):
        for fmt in a.formats:
            f = files[fmt]
            benchlib.drop_caches()
            if fmt == "raw.gz":
                cmd = f"gzip -dc {f} | zstd -q -f -T{a.threads} -3 -o {zst}"
                w, c, m = timed(cmd, shell=True)
            else:
                w, c, m = timed(["zstd", "-q", "-f", f"-T{a.threads}", "-3", f, "-o", zst])
            results.setdefault((fmt, "zstd"), []).append((w, c, m))
            print(f"round {r} {fmt:6} zstd          {w:7.2f} s  cpu {c:7.2f} s", flush=True)
            for lv in a.levels.split(","):
                benchlib.drop_caches()
                cmd = [a.pofvol, "convert", f, "-o", store, "--levels", lv]
                w, c, m = timed(cmd, cg=cg)
                results.setdefault((fmt, lv), []).append((w, c, m))
                print(f"round {r} {fmt:6} convert L={lv:4} {w:7.2f} s  cpu {c:7.2f} s  "
                      f"rss {m:6.0f} MB", flush=True)
    for p in (zst, store):
        if os.path.isdir(p):
            shutil.rmtree(p)
        elif os.path.exists(p):
            os.remove(p)
    print(f"\nmedians over {a.rounds} rounds, {voxel_bytes / 1e9:.2f} GB of voxels, "
          f"{a.threads} threads, convert inside {a.mem_mb} MiB")
    print("| format | run | wall s | MB/s voxels | CPU s | peak RSS MB | zstd/convert |")
    print("|---|---|---|---|---|---|---|")
    for fmt in a.formats:
        zw = statistics.median(w for w, _, _ in results[(fmt, "zstd")])
        for key in ["zstd"] + a.levels.split(","):
            runs = results[(fmt, key)]
            w = statistics.median(x for x, _, _ in runs)
            c = statistics.median(x for _, x, _ in runs)
            m = max(x for _, _, x in runs)
            name = "zstd -3" if key == "zstd" else f"convert --levels {key}"
            ratio = "" if key == "zstd" else f"{zw / w:.2f}"
            rss = "" if key == "zstd" else f"{m:.0f}"
            print(f"| {fmt} | {name} | {w:.1f} | {voxel_bytes / 1e6 / w:.0f} | {c:.1f} | "
                  f"{rss} | {ratio} |")
    os.rmdir(cg)


if __name__ == "__main__":
    main()
