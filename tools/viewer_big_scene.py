#!/usr/bin/env python3
"""The viewer on the 32 GiB phantom: `tools/viewer_measure.py` on STORE (made by
`pofvol synth -o STORE --dims 2048 2048 4096`, its POFs by `pofvol pof STORE --tf
tf/phantom.json --min-level 3`) with tf/phantom.json, 512², `--cache-mb 1024`, the server in
a 2 GiB memory cgroup after the page cache is dropped (root).

    tools/viewer_big_scene.py STORE [-- MORE VIEW FLAGS...]

Prints viewer_measure's JSON line.
"""
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
argv = sys.argv[1:]
extra = argv[argv.index("--") + 1:] if "--" in argv else []
argv = argv[:argv.index("--")] if "--" in argv else argv
if len(argv) != 1:
    sys.exit(__doc__)
store = argv[0]
cmd = [sys.executable, os.path.join(HERE, "viewer_measure.py"), store,
       os.path.join(HERE, "..", "tf", "phantom.json"), "--size", "512x512", "--mem-mb", "2048",
       "--drop-caches", "--", "--cache-mb", "1024", *extra]
sys.exit(subprocess.call(cmd))
