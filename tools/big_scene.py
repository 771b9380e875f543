#!/usr/bin/env python3
"""One cold render of a big store: the 32 GiB scene, say.

    tools/big_scene.py BIN STORE OUTDIR TAG [--mem-mb 2048] [-- render flags...]

Drops the page cache (root), runs `BIN render STORE` with the scene's defaults (TF
../shared/peers/tf/cthead.json, 512x512, step 0.5, view (75, 250), --cache-mb 1024,
--frames 9; flags after `--` are appended and override nothing but add) inside a fresh
memory cgroup of --mem-mb MiB, and prints one JSON line: the process's wall time, the
kernel's read bytes (ru_inblock), peak RSS and cgroup peak, beside the frame's stats
(level, level_bricks, ms_first, ms_median, bytes_read, culled/terminated/cast bricks).
"""
import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import benchlib  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
KEYS = ["level", "level_bricks", "ms_first", "ms_median", "ms_min", "ms_max", "bytes_read",
        "bricks_cast", "bricks_culled_pof", "bricks_culled_feedback", "bricks_terminated",
        "ms_io", "ms_raycast", "ms_total", "samples"]


def main():
    argv = sys.argv[1:]
    extra = []
    if "--" in argv:
        extra = argv[argv.index("--") + 1:]
        argv = argv[:argv.index("--")]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("binary")
    ap.add_argument("store")
    ap.add_argument("outdir")
    ap.add_argument("tag")
    ap.add_argument("--mem-mb", type=int, default=2048)
    ap.add_argument("--tf", default=os.path.join(HERE, "../../shared/peers/tf/cthead.json"))
    a = ap.parse_args(argv)
    os.makedirs(a.outdir, exist_ok=True)
    stats = os.path.join(a.outdir, a.tag + ".json")
    cmd = [a.binary, "render", a.store, "--tf", a.tf, "--size", "512x512", "--step", "0.5",
           "--theta", "75", "--phi", "250", "--cache-mb", "1024", "--frames", "9", "-q",
           "-o", os.path.join(a.outdir, a.tag + ".png"), "--stats", stats] + extra
    cg = benchlib.cgroup(a.mem_mb, "big")
    benchlib.drop_caches()

    def enter():
        with open(os.path.join(cg, "cgroup.procs"), "w") as f:
            f.write(str(os.getpid()))

    t = time.time()
    p = subprocess.Popen(cmd, preexec_fn=enter, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.time() - t
    err = p.stderr.read().decode()
    peak_file = os.path.join(cg, "memory.max_usage_in_bytes")
    peak = int(open(peak_file).read()) if os.path.exists(peak_file) else 0
    os.rmdir(cg)
    s = json.load(open(stats)) if status == 0 else {}
    print(json.dumps({"tag": a.tag, "exit": status >> 8, "wall_s": round(wall, 2),
                      "kernel_read_MB": round(ru.ru_inblock * 512 / 1e6, 1),
                      "maxrss_MiB": round(ru.ru_maxrss / 1024),
                      "cgroup_peak_MiB": round(peak / 2**20),
                      **{k: s.get(k) for k in KEYS}, "stderr": err.strip()[-300:]}))


if __name__ == "__main__":
    main()
