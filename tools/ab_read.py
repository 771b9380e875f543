#!/usr/bin/env python3
"""Cold and warm frame times of two pofvol builds, alternated A/B (how the store
and POF files are read).

    tools/ab_read.py OLD_BIN NEW_BIN STORE TF [--rounds 3] [--frames 15] [render flags...]

Per round and build (A then B): a cold run (sync; echo 3 > /proc/sys/vm/drop_caches; one
frame: ms_first, the stats' bytes_read, and the kernel's block input of the process from
wait4's ru_inblock), then a warm run (--frames N: ms_median). Without permission to drop
caches it says so and the cold figures are not cold. Prints one row a run and the medians.
"""
import json, os, subprocess, sys, tempfile, statistics

def drop():
    try:
        subprocess.run(["sync"], check=True)
        with open("/proc/sys/vm/drop_caches", "w") as f:
            f.write("3\n")
        return True
    except OSError:
        return False

def run(binary, store, tf, extra, frames):
    with tempfile.TemporaryDirectory() as d:
        stats = os.path.join(d, "s.json")
        cmd = [binary, "render", store, "--tf", tf, "-o", os.path.join(d, "o.png"),
               "--stats", stats, "--frames", str(frames)] + extra
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _, status, ru = os.wait4(p.pid, 0)
        err = p.stderr.read().decode()
        if status != 0:
            sys.exit(f"{' '.join(cmd)}: status {status}: {err}")
        s = json.load(open(stats))
        return s, ru.ru_inblock * 512

def main():
    a = sys.argv[1:]
    rounds, frames = 3, 15
    if "--rounds" in a:
        i = a.index("--rounds"); rounds = int(a[i + 1]); del a[i:i + 2]
    if "--frames" in a:
        i = a.index("--frames"); frames = int(a[i + 1]); del a[i:i + 2]
    old, new, store, tf, extra = a[0], a[1], a[2], a[3], a[4:]
    res = {"A": {"cold": [], "warm": [], "bytes": [], "kernel": []},
           "B": {"cold": [], "warm": [], "bytes": [], "kernel": []}}
    cold_ok = True
    for r in range(rounds):
        for tag, b in (("A", old), ("B", new)):
            cold_ok &= drop()
            s, kernel = run(b, store, tf, extra, 0)
            w, _ = run(b, store, tf, extra, frames)
            x = res[tag]
            x["cold"].append(s["ms_first"]); x["bytes"].append(s["bytes_read"])
            x["kernel"].append(kernel); x["warm"].append(w["ms_median"])
            print(f"round {r} {tag}: cold {s['ms_first']:.1f} ms (stats bytes_read "
                  f"{s['bytes_read']}, kernel {kernel}), warm median {w['ms_median']:.2f} ms",
                  flush=True)
    if not cold_ok:
        print("drop_caches not permitted: the cold figures are not cold")
    for tag, name in (("A", old), ("B", new)):
        x = res[tag]
        print(f"{tag} {name}: cold median {statistics.median(x['cold']):.1f} ms, warm median "
              f"{statistics.median(x['warm']):.2f} ms, kernel bytes {statistics.median(x['kernel']):.0f}")

main()
