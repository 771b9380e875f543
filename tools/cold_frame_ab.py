#!/usr/bin/env python3
"""Cold first frames, alternated A/B, under a memory limit, with bytes read by the kernel.

Each round drops the page cache (echo 3 > /proc/sys/vm/drop_caches; needs root) and runs
every variant once, in turn, inside a memory cgroup (cgroup v1 memory controller or cgroup
v2, whichever is mounted) limited to --mem-mb. A variant is NAME=BINARY[,flag,flag...];
every run gets STORE --tf TF --size 512x512 -o /dev/null --stats FILE plus its own flags and
--extra. Prints one line per run and, at the end, per variant the medians of ms_total,
ms_total less set-up, culling and compositing, ms_io, ms_raycast, ms_io_wait, bytes_read
(stats) and the kernel's read bytes (rusage ru_inblock x 512, what /proc/PID/io read_bytes
counts), ms_io + ms_raycast of the same frame beside ms_total (less than their sum: reading and casting overlapped), and each variant's
median ms_total over the first's.

    sudo tools/cold_frame_ab.py --store ph.store --tf tf/phantom.json --rounds 5 \\
        before=/work/pofvol-before-stream after=target/release/pofvol \\
        none=target/release/pofvol,--cull,none --extra "--cache-mb 256"
"""
import argparse
import json
import os
import statistics
import subprocess
import tempfile

import benchlib


def run(cg, cmd):
    def enter():
        with open(os.path.join(cg, "cgroup.procs"), "w") as f:
            f.write(str(os.getpid()))

    p = subprocess.Popen(cmd, preexec_fn=enter, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    err = p.stderr.read().decode()
    p.stderr.close()
    if status != 0:
        raise SystemExit(f"{cmd[0]} failed ({status}): {err}")
    return usage.ru_inblock * 512


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("variants", nargs="+", help="NAME=BINARY[,flag,...]")
    ap.add_argument("--store", required=True)
    ap.add_argument("--tf", required=True)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--mem-mb", type=int, default=512)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--extra", default="", help="flags for every run, space-separated")
    a = ap.parse_args()
    variants = benchlib.variants(a.variants)
    cg = benchlib.cgroup(a.mem_mb, "cold")
    try:
        measure(a, variants, cg)
    finally:
        os.rmdir(cg)


def measure(a, variants, cg):
    """Runs the rounds in cgroup `cg` and prints the runs and the table."""
    rows = {name: [] for name, _, _ in variants}
    keys = ["ms_total", "ms_stream", "ms_io", "ms_raycast", "ms_io_cast", "overlap", "ms_io_wait",
            "bytes_read", "kernel_read"]
    with tempfile.TemporaryDirectory() as tmp:
        stats = os.path.join(tmp, "s.json")
        for r in range(a.rounds):
            for name, binary, flags in variants:
                benchlib.drop_caches()
                cmd = [binary, "render", a.store, "--tf", a.tf, "--size", a.size,
                       "-o", os.path.join(tmp, "x.png"), "--stats", stats]
                cmd += flags + a.extra.split()
                kernel = run(cg, cmd)
                with open(stats) as f:
                    st = json.load(f)
                st["kernel_read"] = kernel
                st.setdefault("ms_io_wait", float("nan"))
                st["ms_io_cast"] = st["ms_io"] + st["ms_raycast"]
                st["overlap"] = st["ms_total"] / st["ms_io_cast"]
                # The frame's wall time less its set-up, culling and compositing: what is
                # left to read and cast in (the pre-stream binary has no ms_order).
                st["ms_stream"] = st["ms_total"] - st.get("ms_order", 0.0) - st["ms_cull"] \
                    - st["ms_composite"]
                rows[name].append(st)
                print(f"round {r} {name}: " + ", ".join(
                    f"{k} {st[k]:.1f}" if k.startswith("ms") else
                    f"{k} {st[k]:.2f}" if k == "overlap" else f"{k} {st[k] / 1e6:.1f} MB"
                    for k in keys), flush=True)
    base = statistics.median(s["ms_total"] for s in rows[variants[0][0]])
    print("\n| variant | ms_total | ms_total − order − cull − composite | ms_io | ms_raycast "
          "| ms_io + ms_raycast | ms_total / (ms_io + ms_raycast) | ms_io_wait | MB read (stats) "
          "| MB read (kernel) | ms_total / first |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, _, _ in variants:
        med = {k: statistics.median(s[k] for s in rows[name]) for k in keys}
        print(f"| {name} | {med['ms_total']:.0f} | {med['ms_stream']:.0f} | {med['ms_io']:.0f}"
              f" | {med['ms_raycast']:.0f}"
              f" | {med['ms_io_cast']:.0f} | {med['overlap']:.2f}"
              f" | {med['ms_io_wait']:.0f} | {med['bytes_read'] / 1e6:.0f}"
              f" | {med['kernel_read'] / 1e6:.0f} | {med['ms_total'] / base:.2f} |")
    first = rows[variants[0][0]]
    for name, _, _ in variants[1:]:
        paired = [s["ms_total"] / f["ms_total"] for s, f in zip(rows[name], first)]
        print(f"{name} / {variants[0][0]}, ms_total round by round: "
              + ", ".join(f"{x:.2f}" for x in paired))


if __name__ == "__main__":
    main()
