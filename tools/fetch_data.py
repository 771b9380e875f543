#!/usr/bin/env python3
"""Downloads the public CT volumes the README, docs/GUIDE.md and tf/*.json use, and writes
them as pofvol reads them: headerless little-endian arrays, X fastest, named
NAME_XxYxZ_TYPE.raw, so `pofvol convert FILE.raw -o STORE` needs no flags but --spacing.

Each file is rebuilt from its public source at a pinned commit and checked against the
SHA-256 of the volumes the project tests with (shared/data/README.md says the same of
each: where it comes from, its spacing, orientation and licence). Only the standard library
is used; run it where the network reaches GitHub (it is not run by CI):

    python3 tools/fetch_data.py [DIR] [NAME ...]     # default DIR: data/, every volume

The phantom (`tf/phantom.json`) needs no download: `pofvol synth -o p.store --dims 256 256 256`.
"""

import gzip
import hashlib
import os
import struct
import sys
import urllib.request

RAW = "https://raw.githubusercontent.com/{repo}/{commit}/{path}"

VTK_JS = ("Kitware/vtk-js", "6e1d799c77c522623e94a0d587e7dbf146c1ed2d")
SCIVIS = ("neurolabusc/VolumeRenderingData", "d15be4d1863d1372270e38d8fe95bffaf80cce3a")

# name: (output file, spacing for convert, source description, SHA-256 of the output)
VOLUMES = {
    "cthead": (
        "cthead_256x256x113_uint16.raw",
        "1 1 2",
        "UNC/Stanford CT cadaver head, 113 big-endian 16-bit slices "
        "(yangrc1234/UnityIsoSurfaceVolumeRenderer, CThead/CThead.N); tf/cthead.json",
        "8a378356d37fc55a977032375b1bd34298c0b137167dd0f05e025d66e0ae5d94",
    ),
    "chest": (
        "lidc_chest_256x256x133_uint8.raw",
        "1.40625 1.40625 2.5",
        "chest CT, vtk-js sample LIDC2 (Kitware/vtk-js, BSD-3-Clause); tf/chest.json",
        "d697a46dadafc1b2e08b9c088e7e78b905c3ddfa602f397992f54cd593ec8b25",
    ),
    "headsq": (
        "headsq_64x64x93_uint16.raw",
        "3.2 3.2 1.5",
        "VTK headsq quarter-resolution head CT (Kitware/vtk-js); tf/headsq.json",
        "35b0a0101e612dc83ff56295b09e1ac95c8462198def11a8db1297f8aed3e5f6",
    ),
    "tooth": (
        "tooth_103x94x161_uint16.raw",
        "1 1 1",
        "CT of a tooth, big-endian (CIBC-Internal/Seg3DData, MIT); tf/tooth.json",
        "0149b5fa6dc38d5314bae74f2644b4f76b6da98129b0156a967960b450735a74",
    ),
    "engine": (
        "engine_256x256x128_uint8.raw",
        "1 1 1",
        "GE engine block CT, OpenSciVis (neurolabusc/VolumeRenderingData, MIT); tf/engine.json",
        "0824611d5656143ee2d6fb4ad5cec3b6f64e1736b34e66217f5375da9fb63575",
    ),
    "bonsai": (
        "bonsai_256x256x256_uint8.raw",
        "1 1 1",
        "CT of a bonsai tree by Stefan Roettger, OpenSciVis (neurolabusc/VolumeRenderingData)",
        "d5c346c6c7507e88ba2bb93700d1223188f0566a93956ede73ea2df9559c2e4e",
    ),
}


def get(repo, commit, path):
    url = RAW.format(repo=repo, commit=commit, path=path)
    with urllib.request.urlopen(url, timeout=120) as r:
        return r.read()


def swap16(b):
    """Big-endian 16-bit words to little-endian."""
    n = len(b) // 2
    return struct.pack("<%dH" % n, *struct.unpack(">%dH" % n, b))


def nifti_voxels(b):
    """The voxels of a single-file little-endian NIfTI-1 (gzip'd or not)."""
    if b[:2] == b"\x1f\x8b":
        b = gzip.decompress(b)
    if struct.unpack("<i", b[:4])[0] != 348:
        raise ValueError("not a little-endian NIfTI-1 file")
    return b[int(struct.unpack("<f", b[108:112])[0]):]


def build(name):
    if name == "cthead":
        repo, commit = "yangrc1234/UnityIsoSurfaceVolumeRenderer", "c7481a818d4db5078172f4ee9577b6df98f42e93"
        return b"".join(swap16(get(repo, commit, "CThead/CThead.%d" % i)) for i in range(1, 114))
    if name == "chest":
        return gzip.decompress(get(*VTK_JS, "Data/volume/LIDC2.vti/data/b1ad142a1ebc80f957fcdc329e876d51.gz"))
    if name == "headsq":
        # Int16 in the source, every value >= 0: the same bytes as uint16.
        return gzip.decompress(get(*VTK_JS, "Data/volume/headsq.vti/data/1839938295fe4f0839c9df8d9fa67137.gz"))
    if name == "tooth":
        repo, commit = "CIBC-Internal/Seg3DData", "cbe9eeabbfaeebdd6d05521ff31464e929491966"
        return swap16(get(repo, commit, "test/small_volumes/tooth.raw"))
    if name in ("engine", "bonsai"):
        return nifti_voxels(get(*SCIVIS, "OpenSciVis/%s.nii.gz" % name))
    raise KeyError(name)


def main():
    args = sys.argv[1:]
    out = args.pop(0) if args and args[0] not in VOLUMES else "data"
    names = args or list(VOLUMES)
    unknown = [n for n in names if n not in VOLUMES]
    if unknown:
        sys.exit("fetch_data.py: unknown volume(s) %s; known: %s" % (", ".join(unknown), ", ".join(VOLUMES)))
    os.makedirs(out, exist_ok=True)
    failed = 0
    for name in names:
        file, spacing, what, sha = VOLUMES[name]
        path = os.path.join(out, file)
        if os.path.exists(path) and hashlib.sha256(open(path, "rb").read()).hexdigest() == sha:
            print("%s: already there" % path)
            continue
        print("%s: %s" % (name, what))
        try:
            data = build(name)
        except Exception as e:  # one line per volume, then the next
            print("  failed: %s" % e, file=sys.stderr)
            failed += 1
            continue
        got = hashlib.sha256(data).hexdigest()
        if got != sha:
            print("  failed: SHA-256 %s, expected %s (the source changed?)" % (got, sha), file=sys.stderr)
            failed += 1
            continue
        tmp = path + ".part"
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
        print("  %s (%d bytes); pofvol convert %s -o %s.store --spacing %s" % (path, len(data), path, name, spacing))
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
