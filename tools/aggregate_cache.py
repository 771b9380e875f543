#!/usr/bin/env python3
"""The ranks' caches as one memory: bytes read per *warm* frame of `mpirun -np N pofvol render`
against N, each rank with the same --cache-mb.

  tools/aggregate_cache.py --bin target/release/pofvol STORE --tf TF [--ranks 1,2,4,8,16]
      [--size 512x512] [--lod 0] [--cache-mb 512] [--frames 2] [--threads 1]
      [--extra 'render flags'] [--json OUT]

For each N: one mpirun job (N = 1 too: one rank renders as one process), a cold first frame
and --frames warm ones of the store's default view, `--cull none` (no POFs needed; bricks
behind pixels that have all stopped are still skipped). Prints one row per N: bytes read in
the cold frame, the mean per warm frame and each rank's share of the last warm frame, the
bricks cast, the warm frame time. Ranks past the cores are
oversubscribed (--oversubscribe); the row says the job's cache memory (N × --cache-mb) against
the machine's. Needs mpirun (Open MPI: runs as root with OMPI_ALLOW_RUN_AS_ROOT)."""
import argparse
import json
import os
import subprocess
import sys
import tempfile


def mem_total_mb():
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) // 1024
    return 0


def run(a, n, d):
    stats = os.path.join(d, f"s{n}.json")
    cmd = ["mpirun", "--oversubscribe", "-np", str(n), a.bin, "render", a.store, "--tf", a.tf,
           "--size", a.size, "--lod", a.lod, "--cull", "none", "--cache-mb", str(a.cache_mb),
           "--threads", str(a.threads), "--frames", str(a.frames),
           "-o", os.path.join(d, f"i{n}.png"), "--stats", stats] + a.extra.split()
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_btl_base_warn_component_unused="0",
               OMPI_MCA_btl_vader_single_copy_mechanism="none")
    subprocess.run(cmd, check=True, env=env)
    with open(stats) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("store")
    ap.add_argument("--tf", required=True)
    ap.add_argument("--ranks", default="1,2,4,8,16")
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--lod", default="0")
    ap.add_argument("--cache-mb", type=int, default=512)
    ap.add_argument("--frames", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--extra", default="", help="more render flags, one string")
    ap.add_argument("--json")
    a = ap.parse_args()
    mem = mem_total_mb()
    print(f"# {a.store} {a.size} --lod {a.lod} --cull none --cache-mb {a.cache_mb} per rank, "
          f"--threads {a.threads}, {a.frames} warm frames; {os.cpu_count()} cores, "
          f"{mem} MB RAM", flush=True)
    print("ranks  caches_MB  cold_MB  warm_MB/frame  warm per rank (MB)        bricks_cast  "
          "warm_ms", flush=True)
    out = {}
    with tempfile.TemporaryDirectory() as d:
        for n in [int(x) for x in a.ranks.split(",")]:
            s = run(a, n, d)
            out[n] = s
            warm = s.get("warm_bytes_read", [])
            per_rank = " ".join(f"{r['bytes_read'] / 1e6:.0f}" for r in s.get("warm_rank_stats", []))
            print(f"{n:5d} {n * a.cache_mb:10d} {s['bytes_read'] / 1e6:8.0f} "
                  f"{sum(warm) / max(len(warm), 1) / 1e6:14.1f}  {per_rank:<25} "
                  f"{s['bricks_cast']:11d} "
                  f"{s.get('ms_median', 0):8.0f}", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f)


if __name__ == "__main__":
    sys.exit(main())
