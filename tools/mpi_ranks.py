#!/usr/bin/env python3
"""Frame time per stage, bytes per rank and compositing cost of `mpirun -np N pofvol render`
against one process: for each N, a cold first frame (the store's pages dropped from the page
cache with posix_fadvise(DONTNEED), nothing else touched) and the median of warm frames
(--frames). Prints one table row per run and writes every stats object to --json.

  tools/mpi_ranks.py --bin target/release/pofvol STORE --tf TF [--ranks 1,2,4]
      [--size 512x512] [--frames 5] [--rounds 2] [--extra 'render flags']

Runs alternate (one process, then each N, then again) so that the shared machine's load
falls on all alike; the figures are medians over --rounds. Needs mpirun (Open MPI: runs as
root with OMPI_ALLOW_RUN_AS_ROOT, oversubscribed past the cores)."""
import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import tempfile


def evict(store):
    for p in [store] + glob.glob(store + ".pof*"):
        fd = os.open(p, os.O_RDONLY)
        try:
            os.fsync(fd)
        except OSError:
            pass
        os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        os.close(fd)


def run(args, n, extra, out_dir):
    stats = os.path.join(out_dir, f"s{n}.json")
    cmd = [args.bin, "render", args.store, "--tf", args.tf, "--size", args.size,
           "--frames", str(args.frames), "-o", os.path.join(out_dir, f"i{n}.png"),
           "--stats", stats] + extra
    if n > 0:
        cmd = ["mpirun", "--oversubscribe", "-np", str(n)] + cmd
    evict(args.store)
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    subprocess.run(cmd, check=True, env=env)
    with open(stats) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("store")
    ap.add_argument("--tf", required=True)
    ap.add_argument("--ranks", default="1,2,4")
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json")
    ap.add_argument("--extra", default="", help="more render flags, one string")
    args = ap.parse_args()
    args.extra = args.extra.split()
    ranks = [0] + [int(x) for x in args.ranks.split(",")]  # 0: one process, no mpirun
    results = {n: [] for n in ranks}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.rounds):
            for n in ranks:
                results[n].append(run(args, n, args.extra, d))
    med = lambda xs: statistics.median(xs)
    print(f"# {args.store} {args.size} {' '.join(args.extra)}; medians of {args.rounds} rounds")
    print("ranks  cold_ms  warm_ms  warm: order cull    io  cast  comp   visible  bytes/rank (cold, MB)"
          "  frag_MB  recast_px")
    for n in ranks:
        rs = results[n]
        ws = lambda k: med([r["warm_stages"][k] for r in rs])
        per_rank = ""
        if n > 0:
            per_rank = " ".join(
                f"{med([r['rank_stats'][i]['bytes_read'] for r in rs]) / 1e6:.1f}" for i in range(n))
        else:
            per_rank = f"{med([r['bytes_read'] for r in rs]) / 1e6:.1f}"
        print(f"{n if n else 'one':>5} {med([r['ms_first'] for r in rs]):8.0f} "
              f"{med([r['ms_median'] for r in rs]):8.0f}   {ws('ms_order'):6.1f} {ws('ms_cull'):5.1f} "
              f"{ws('ms_io'):5.1f} {ws('ms_raycast'):5.0f} {ws('ms_composite'):5.1f}   "
              f"{rs[0]['bricks_visible']:7d}  {per_rank:>20}  "
              f"{med([r.get('fragment_bytes', 0) for r in rs]) / 1e6:7.1f}  "
              f"{med([r.get('recast_pixels', 0) for r in rs]):9.0f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({str(n): results[n] for n in ranks}, f)


if __name__ == "__main__":
    sys.exit(main())
