#!/usr/bin/env python3
"""The viewer on the 32 GiB phantom, as the issue's goals say: `tools/viewer_measure.py` on
/work/data/phantom2048x2048x4096.store with tf/phantom.json (its POFs at levels ≥ 3 beside
it), 512², `--cache-mb 1024`, the server in a 2 GiB memory cgroup after the page cache is
dropped (root).

    tools/viewer_big_scene.py [STORE] [-- MORE VIEW FLAGS...]

Prints viewer_measure's JSON line.
"""
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
argv = sys.argv[1:]
extra = argv[argv.index("--") + 1:] if "--" in argv else []
argv = argv[:argv.index("--")] if "--" in argv else argv
store = argv[0] if argv else "/work/data/phantom2048x2048x4096.store"
cmd = [sys.executable, os.path.join(HERE, "viewer_measure.py"), store,
       os.path.join(HERE, "..", "tf", "phantom.json"), "--size", "512x512", "--mem-mb", "2048",
       "--drop-caches", "--", "--cache-mb", "1024", *extra]
sys.exit(subprocess.call(cmd))
