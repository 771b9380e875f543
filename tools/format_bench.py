#!/usr/bin/env python3
"""Conversion throughput and peak memory per input format.

    python3 tools/format_bench.py [--dims X Y Z] [--limit 1G] [--out /tmp/fmtbench] [--keep]

Writes one u16 volume of DIMS (default 1024 1024 1024: 2 GiB) as an OME-Zarr (Zarr v3, zstd,
chunks 64^3), a folder of TIFF slices (zlib) and a DICOM series, with zarr-python, tifffile
and pydicom (pip install zarr tifffile pydicom numpy), slice by slice. Then, for each input
and for the fixtures in ../shared/data/formats: `pofvol convert` inside a memory cgroup of
LIMIT (cgroup v2 memory.max, else a v1 child of our memory cgroup; else no limit, said so),
and reading the same voxels with the Python tool that wrote them (chunk row by chunk row,
slice by slice: the reader's own streaming). Peak RSS is /usr/bin/time's maximum resident
set of each process; MB/s is voxel bytes (10^6) per wall second. Prints a Markdown table.
Everything written goes under OUT and is deleted at the end unless --keep.
"""
import argparse
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
BIN = os.environ.get("BIN", os.path.join(ROOT, "target/release/pofvol"))
SHARED = os.path.join(ROOT, "..", "shared", "data", "formats")


def slice_of(z, ny, nx):
    import numpy as np
    y, x = np.mgrid[0:ny, 0:nx]
    return ((x * 7 + y * 3 + z * 11) % 4096).astype("u2")


def write_zarr(path, dims):
    import zarr
    from zarr.codecs import ZstdCodec
    nx, ny, nz = dims
    g = zarr.open_group(path, mode="w", zarr_format=3)
    a = g.create_array("s0", shape=(nz, ny, nx), dtype="u2", chunks=(64, 64, 64),
                       compressors=ZstdCodec(level=3))
    import numpy as np
    for z0 in range(0, nz, 64):
        z1 = min(nz, z0 + 64)
        a[z0:z1] = np.stack([slice_of(z, ny, nx) for z in range(z0, z1)])
    g.attrs["ome"] = {"version": "0.5", "multiscales": [{
        "axes": [{"name": n, "type": "space"} for n in "zyx"],
        "datasets": [{"path": "s0", "coordinateTransformations": [
            {"type": "scale", "scale": [1.0, 1.0, 1.0]}]}]}]}


def write_tiff(path, dims):
    import tifffile
    nx, ny, nz = dims
    os.makedirs(path, exist_ok=True)
    for z in range(nz):
        tifffile.imwrite(os.path.join(path, f"slice_{z:05d}.tif"), slice_of(z, ny, nx),
                         compression="zlib")


def write_dicom(path, dims):
    import pydicom
    from pydicom.dataset import FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
    nx, ny, nz = dims
    os.makedirs(path, exist_ok=True)
    series = generate_uid()
    for z in range(nz):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = FileDataset(None, {}, file_meta=meta, preamble=b"\0" * 128)
        ds.SOPClassUID = meta.MediaStorageSOPClassUID
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.SeriesInstanceUID = series
        ds.Modality = "CT"
        ds.Rows, ds.Columns = ny, nx
        ds.PixelSpacing = [1, 1]
        ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
        ds.ImagePositionPatient = [0, 0, z]
        ds.SamplesPerPixel = 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit = 16, 12, 11
        ds.PixelRepresentation = 0
        ds.RescaleSlope, ds.RescaleIntercept = 1, 0
        ds.PixelData = slice_of(z, ny, nx).tobytes()
        ds.save_as(os.path.join(path, f"IM{z:05d}.dcm"), enforce_file_format=True)


def read_zarr(path):
    import zarr
    g = zarr.open_group(path, mode="r")
    name = g.attrs.get("ome", g.attrs).get("multiscales")[0]["datasets"][0]["path"]
    a = g[name]
    depth = a.chunks[0]
    n = 0
    for z0 in range(0, a.shape[0], depth):
        n += a[z0:z0 + depth].nbytes
    return n


def read_tiff(path):
    import tifffile
    n = 0
    for f in sorted(os.listdir(path)):
        n += tifffile.imread(os.path.join(path, f)).nbytes
    return n


def read_dicom(path):
    import pydicom
    n = 0
    for f in sorted(os.listdir(path)):
        n += pydicom.dcmread(os.path.join(path, f)).pixel_array.nbytes
    return n


READERS = {"zarr": read_zarr, "tiff": read_tiff, "dicom": read_dicom}


class Limit:
    """A memory cgroup of `limit` bytes that commands join (v2, else v1, else none)."""

    def __init__(self, limit):
        self.procs = None
        self.dir = None
        self.kind = "none"
        me = open("/proc/self/cgroup").read().splitlines()
        v2 = "/sys/fs/cgroup/cgroup.controllers"
        tries = []
        if os.path.exists(v2) and "memory" in open(v2).read():
            base = next(l.split(":", 2)[2] for l in me if l.startswith("0::"))
            tries.append(("cgroup2", f"/sys/fs/cgroup{base}/pofvol-fmt-{os.getpid()}",
                          "memory.max"))
        for l in me:
            parts = l.split(":", 2)
            if parts[1] == "memory":
                tries.append(("cgroup1",
                              f"/sys/fs/cgroup/memory{parts[2]}/pofvol-fmt-{os.getpid()}",
                              "memory.limit_in_bytes"))
        for kind, d, knob in tries:
            try:
                os.makedirs(d, exist_ok=True)
                open(os.path.join(d, knob), "w").write(str(limit))
                if kind == "cgroup1":
                    try:
                        open(os.path.join(d, "memory.memsw.limit_in_bytes"), "w").write(str(limit))
                    except OSError:
                        pass
                self.kind, self.dir, self.procs = kind, d, os.path.join(d, "cgroup.procs")
                return
            except OSError:
                try:
                    os.rmdir(d)
                except OSError:
                    pass

    def wrap(self, cmd):
        if not self.procs:
            return cmd
        return ["sh", "-c", f'echo $$ > {self.procs} && exec "$@"', "sh"] + cmd

    def close(self):
        if self.dir:
            try:
                os.rmdir(self.dir)
            except OSError:
                pass


def timed(cmd):
    """(wall s, peak RSS MB, ok) of one command under /usr/bin/time -v."""
    t = time.time()
    p = subprocess.run(["/usr/bin/time", "-v"] + cmd, capture_output=True, text=True)
    wall = time.time() - t
    rss = 0
    for line in p.stderr.splitlines():
        if "Maximum resident set size" in line:
            rss = int(line.split()[-1]) / 1024
    if p.returncode != 0:
        sys.stderr.write(p.stderr[-2000:])
    return wall, rss, p.returncode == 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dims", type=int, nargs=3, default=[1024, 1024, 1024])
    ap.add_argument("--limit", default="1G")
    ap.add_argument("--out", default="/tmp/fmtbench")
    ap.add_argument("--keep", action="store_true")
    ap.add_argument("--formats", default="zarr,tiff,dicom")
    ap.add_argument("--read", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.read:  # internal: python3 format_bench.py --read FORMAT PATH
        fmt, path = a.read.split(":", 1)
        print(READERS[fmt](path))
        return
    mult = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}
    limit = int(a.limit[:-1]) * mult[a.limit[-1]] if a.limit[-1] in mult else int(a.limit)
    os.makedirs(a.out, exist_ok=True)
    inputs = []
    for fmt, name, nbytes in [("zarr", "cthead.ome.zarr", 256 * 256 * 113 * 2),
                              ("tiff", "tooth_tiff", 103 * 94 * 161 * 2),
                              ("dicom", "headsq_dicom", 64 * 64 * 93 * 2)]:
        p = os.path.join(SHARED, name)
        if os.path.exists(p):
            inputs.append((fmt, f"fixture {name}", p, nbytes))
    nx, ny, nz = a.dims
    big = nx * ny * nz * 2
    writers = {"zarr": write_zarr, "tiff": write_tiff, "dicom": write_dicom}
    for fmt in a.formats.split(","):
        p = os.path.join(a.out, f"big.{fmt}" + (".ome.zarr" if fmt == "zarr" else ""))
        t = time.time()
        if not os.path.exists(p):
            writers[fmt](p, a.dims)
        sys.stderr.write(f"wrote {p} in {time.time() - t:.0f} s\n")
        inputs.append((fmt, f"{nx}x{ny}x{nz} u16 ({big / 2**30:.1f} GiB)", p, big))
    lim = Limit(limit)
    print(f"memory limit {a.limit} via {lim.kind}; load average {os.getloadavg()[0]:.1f}\n")
    print("| format | input | voxel MB | pofvol convert MB/s | peak RSS MB | python read MB/s "
          "| python peak RSS MB |")
    print("|---|---|---|---|---|---|---|")
    try:
        for fmt, what, path, nbytes in inputs:
            store = os.path.join(a.out, "out.store")
            if os.path.exists(store):
                os.remove(store)
            w1, r1, ok1 = timed(lim.wrap([BIN, "convert", path, "-o", store]))
            w2, r2, ok2 = timed(lim.wrap([sys.executable, os.path.abspath(__file__),
                                          "--read", f"{fmt}:{path}"]))
            mb = nbytes / 1e6
            c1 = f"{mb / w1:.0f}" if ok1 else "FAILED"
            c2 = f"{mb / w2:.0f}" if ok2 else "FAILED"
            print(f"| {fmt} | {what} | {mb:.0f} | {c1} | {r1:.0f} | {c2} | {r2:.0f} |",
                  flush=True)
    finally:
        lim.close()
        if not a.keep:
            shutil.rmtree(a.out, ignore_errors=True)


if __name__ == "__main__":
    main()
