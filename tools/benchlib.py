"""What the A/B tools in tools/ share: a memory cgroup, dropping the page cache, and
NAME=BINARY[,flag,...] variants. Needs root for the first two."""
import os


def cgroup(mem_mb, tag):
    """A fresh memory cgroup directory limited to `mem_mb` MiB (cgroup v1 memory
    controller if mounted, else v2); write a pid into its cgroup.procs to join it."""
    name = f"pofvol-{tag}-{os.getpid()}"
    v1 = "/sys/fs/cgroup/memory"
    if os.path.isdir(v1):
        d = os.path.join(v1, name)
        limit = "memory.limit_in_bytes"
    else:
        d = os.path.join("/sys/fs/cgroup", name)
        limit = "memory.max"
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, limit), "w") as f:
        f.write(str(mem_mb << 20))
    return d


def drop_caches():
    """Writes dirty pages back and drops the page cache (echo 3 > drop_caches)."""
    os.sync()
    with open("/proc/sys/vm/drop_caches", "w") as f:
        f.write("3\n")


def variants(specs):
    """(name, binary, flags) of each NAME=BINARY[,flag,flag...]."""
    out = []
    for v in specs:
        name, spec = v.split("=", 1)
        binary, *flags = spec.split(",")
        out.append((name, binary, flags))
    return out
