#!/usr/bin/env python3
"""Writes the tiny format fixtures that tests/formats.rs reads, with the ecosystem's own tools
(zarr-python 3 + numcodecs, tifffile, pydicom): layouts the shared fixtures do not cover.

Every voxel is a formula of its position (see `volume` below and `expected` in
tests/formats.rs), so a test checks each voxel without a raw file beside the fixture.
Run: pip install zarr numcodecs tifffile pydicom numpy; python3 crates/cli/tests/data/formats/make.py
"""
import os
import random
import shutil
import sys

import numpy as np

OUT = os.path.dirname(os.path.abspath(__file__))
X, Y, Z = 13, 11, 9  # small, odd, and not multiples of any chunk size


def volume(dtype, t=0, c=0, shape=(Z, Y, X)):
    z, y, x = np.meshgrid(*[np.arange(n) for n in shape], indexing="ij")
    v = (x + 3 * y + 7 * z + 11 * t + 17 * c) % 251
    if dtype == "u1":
        return v.astype("u1")
    if dtype == "u2":
        return (v * 250 + 3).astype("u2")
    if dtype == "i2":
        return (v * 130 - 16000).astype("i2")
    return (v * 0.25 - 20.0).astype("f4")


def clean(path):
    if os.path.isdir(path):
        shutil.rmtree(path)
    elif os.path.exists(path):
        os.remove(path)


def zarr_v2_blosc_tczyx():
    """NGFF 0.4 on Zarr v2: t, c, z, y, x; blosc (lz4, shuffle); scale and translation, and a
    multiscale-level scale; u8; a second level halving every axis."""
    import zarr
    from numcodecs import Blosc

    path = os.path.join(OUT, "v2_blosc_tczyx.ome.zarr")
    clean(path)
    g = zarr.open_group(path, mode="w", zarr_format=2)
    data = np.stack([np.stack([volume("u1", t, c) for c in range(3)]) for t in range(2)])
    a = g.create_array("0", shape=data.shape, dtype="u1", chunks=(1, 1, 4, 5, 6),
                       compressors=Blosc(cname="lz4", clevel=5, shuffle=Blosc.SHUFFLE))
    a[:] = data
    half = data[:, :, ::2, ::2, ::2]
    b = g.create_array("1", shape=half.shape, dtype="u1", chunks=(1, 1, 4, 5, 6),
                       compressors=Blosc(cname="lz4", clevel=5, shuffle=Blosc.SHUFFLE))
    b[:] = half
    g.attrs["multiscales"] = [{
        "version": "0.4",
        "axes": [{"name": "t", "type": "time"}, {"name": "c", "type": "channel"},
                 {"name": "z", "type": "space", "unit": "micrometer"},
                 {"name": "y", "type": "space", "unit": "micrometer"},
                 {"name": "x", "type": "space", "unit": "micrometer"}],
        "datasets": [
            {"path": "0", "coordinateTransformations": [
                {"type": "scale", "scale": [1.0, 1.0, 2.5, 0.5, 0.25]},
                {"type": "translation", "translation": [0.0, 0.0, 10.0, -4.0, 3.0]}]},
            {"path": "1", "coordinateTransformations": [
                {"type": "scale", "scale": [1.0, 1.0, 5.0, 1.0, 0.5]},
                {"type": "translation", "translation": [0.0, 0.0, 11.25, -3.75, 3.125]}]},
        ],
        "coordinateTransformations": [{"type": "scale", "scale": [1.0, 1.0, 2.0, 2.0, 2.0]}],
    }]


def zarr_v2_gzip_i16():
    """NGFF 0.4 on Zarr v2: z, y, x; gzip; i16; big-endian dtype."""
    import zarr
    from numcodecs import GZip

    path = os.path.join(OUT, "v2_gzip_i16.ome.zarr")
    clean(path)
    g = zarr.open_group(path, mode="w", zarr_format=2)
    a = g.create_array("s0", shape=(Z, Y, X), dtype=">i2", chunks=(2, 11, 7),
                       compressors=GZip(level=6))
    a[:] = volume("i2")
    g.attrs["multiscales"] = [{
        "version": "0.4",
        "axes": [{"name": n, "type": "space"} for n in "zyx"],
        "datasets": [{"path": "s0", "coordinateTransformations": [
            {"type": "scale", "scale": [3.0, 2.0, 1.0]}]}],
    }]


def zarr_v3_sharded_f32():
    """NGFF 0.5 on Zarr v3: c, z, y, x; sharding (shards 4x8x8 of inner chunks 2x4x4,
    crc32c index), zstd inside; f32."""
    import zarr
    from zarr.codecs import ZstdCodec

    path = os.path.join(OUT, "v3_sharded_f32.ome.zarr")
    clean(path)
    g = zarr.open_group(path, mode="w", zarr_format=3)
    data = np.stack([volume("f4", 0, c) for c in range(2)])
    a = g.create_array("s0", shape=data.shape, dtype="f4", shards=(1, 4, 8, 8),
                       chunks=(1, 2, 4, 4), compressors=ZstdCodec(level=3),
                       dimension_names=["c", "z", "y", "x"])
    a[:] = data
    g.attrs["ome"] = {"version": "0.5", "multiscales": [{
        "axes": [{"name": "c", "type": "channel"}] +
                [{"name": n, "type": "space"} for n in "zyx"],
        "datasets": [{"path": "s0", "coordinateTransformations": [
            {"type": "scale", "scale": [1.0, 0.75, 0.5, 0.5]}]}],
    }]}


def zarr_v3_blosc_u16():
    """NGFF 0.5 on Zarr v3: z, y, x; blosc (zstd, bitshuffle) chunks; u16."""
    import zarr
    from zarr.codecs import BloscCodec

    path = os.path.join(OUT, "v3_blosc_u16.ome.zarr")
    clean(path)
    g = zarr.open_group(path, mode="w", zarr_format=3)
    a = g.create_array("0", shape=(Z, Y, X), dtype="u2", chunks=(4, 4, 8),
                       compressors=BloscCodec(cname="zstd", clevel=3, shuffle="bitshuffle"),
                       dimension_names=["z", "y", "x"])
    a[:] = volume("u2")
    g.attrs["ome"] = {"version": "0.5", "multiscales": [{
        "axes": [{"name": n, "type": "space"} for n in "zyx"],
        "datasets": [{"path": "0", "coordinateTransformations": [
            {"type": "scale", "scale": [1.0, 1.0, 1.0]}]}],
    }]}


def tiffs():
    import tifffile

    # Multi-page u8, LZW, strips of 3 rows.
    p = os.path.join(OUT, "pages_u8_lzw.tif")
    clean(p)
    tifffile.imwrite(p, volume("u1"), compression="lzw", rowsperstrip=3)
    # BigTIFF, f32, tiles of 16x16, deflate.
    p = os.path.join(OUT, "bigtiff_f32_tiled.tif")
    clean(p)
    tifffile.imwrite(p, volume("f4"), bigtiff=True, tile=(16, 16), compression="zlib")
    # ImageJ hyperstack, i16 is not allowed by ImageJ: u16 with ImageJ spacing, uncompressed.
    p = os.path.join(OUT, "imagej_u16.tif")
    clean(p)
    tifffile.imwrite(p, volume("u2"), imagej=True, resolution=(1 / 0.4, 1 / 0.6),
                     metadata={"spacing": 1.75, "unit": "um", "axes": "ZYX"})
    # A folder of i16 slices named without zero padding (img_0, img_5, ..., img_40): name
    # order would put img_10 second; natural order must not.
    d = os.path.join(OUT, "slices_i16")
    clean(d)
    os.makedirs(d)
    for k, s in enumerate(volume("i2")):
        tifffile.imwrite(os.path.join(d, "img_%d.tiff" % (5 * k)), s, compression="zlib")


def dicom_series(path, vol, series, spacing, slope, intercept, signed, start=0,
                 orientation=(1.0, 0.0, 0.0, 0.0, 1.0, 0.0), name="S"):
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid, CTImageStorage

    order = list(range(vol.shape[0]))
    random.Random(3).shuffle(order)
    r = np.array(orientation[:3])
    c = np.array(orientation[3:])
    n = np.cross(r, c)
    for i, k in enumerate(order):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = CTImageStorage
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID, ds.SOPInstanceUID = CTImageStorage, meta.MediaStorageSOPInstanceUID
        ds.Modality, ds.PatientName, ds.PatientID = "CT", "Tiny^Fixture", "0"
        ds.SeriesInstanceUID = series
        ds.InstanceNumber = vol.shape[0] - k  # reversed: order must not come from here
        pos = np.array([5.0, -7.0, 0.0]) + (start + k) * spacing[2] * n
        ds.ImagePositionPatient = [float(v) for v in pos]
        ds.ImageOrientationPatient = list(orientation)
        ds.PixelSpacing = [float(spacing[1]), float(spacing[0])]
        ds.SliceThickness = 99.0  # lies: spacing must come from the positions
        ds.Rows, ds.Columns = vol.shape[1], vol.shape[2]
        ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit = 16, 12, 11
        ds.PixelRepresentation = 1 if signed else 0
        ds.RescaleIntercept, ds.RescaleSlope = intercept, slope
        ds.PixelData = np.ascontiguousarray(vol[k].astype("<i2" if signed else "<u2")).tobytes()
        ds.save_as(os.path.join(path, "%s%03d.dcm" % (name, i)), enforce_file_format=True)


def dicoms():
    """Two series in one folder: A (12-bit unsigned, slope 1, intercept -1024: i16 HU, an
    oblique orientation whose normal points down) and B (12-bit signed, slope 0.5: f32)."""
    d = os.path.join(OUT, "dicom_two_series")
    clean(d)
    os.makedirs(d)
    z, y, x = np.meshgrid(np.arange(6), np.arange(5), np.arange(7), indexing="ij")
    a = (x * 100 + y * 10 + z * 300) % 4096
    b = (x * 37 - y * 50 + z * 90) % 2048 - 1024
    dicom_series(d, a, "1.2.826.0.1.3680043.8.498.1", (0.7, 0.9, 2.5), 1.0, -1024.0, False,
                 orientation=(0.0, 1.0, 0.0, 1.0, 0.0, 0.0), name="A")
    dicom_series(d, b, "1.2.826.0.1.3680043.8.498.2", (1.0, 1.0, 1.25), 0.5, 10.0, True,
                 name="B")


def main():
    zarr_v2_blosc_tczyx()
    zarr_v2_gzip_i16()
    zarr_v3_sharded_f32()
    zarr_v3_blosc_u16()
    tiffs()
    dicoms()


if __name__ == "__main__":
    sys.exit(main())
