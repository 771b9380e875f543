//! The store's pyramid and the single-pass converter: levels hold the documented 2×2×2
//! means (odd edges, rounding), index min/max are the bricks' own, the bytes do not depend
//! on the thread count, `add_levels` equals converting with levels, and version-1 stores
//! still open.

use pofvol_bricks::{
    add_levels, convert, open_source, ConvertOptions, Dtype, Levels, SourceOverrides, Store,
};
use std::path::{Path, PathBuf};

/// A deterministic, not very compressible u16 volume.
fn voxels(dims: [u64; 3], seed: u64) -> Vec<u16> {
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            // A smooth ramp plus noise, so bricks differ and compress somewhat.
            ((i % 997) as u64 * 37 + (s % 500)) as u16
        })
        .collect()
}

fn write_raw(dir: &Path, dims: [u64; 3], v: &[u16]) -> PathBuf {
    let path = dir.join(format!("v_{}x{}x{}_uint16.raw", dims[0], dims[1], dims[2]));
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(&path, bytes).unwrap();
    path
}

fn convert_file(raw: &Path, target: &Path, opts: &ConvertOptions) {
    let mut src = open_source(raw, &SourceOverrides::default()).unwrap();
    convert(src.as_mut(), raw, target, opts, &|_, _| {}).unwrap();
}

fn opts(brick: u32, levels: Levels) -> ConvertOptions {
    ConvertOptions {
        brick,
        levels,
        ..ConvertOptions::default()
    }
}

/// The next level by the documented rule, computed on the whole volume.
fn halve(v: &[u16], d: [u64; 3]) -> (Vec<u16>, [u64; 3]) {
    let h = d.map(|x| x.div_ceil(2));
    let at = |x: u64, y: u64, z: u64| v[(x + d[0] * (y + d[1] * z)) as usize] as u32;
    let mut out = Vec::with_capacity((h[0] * h[1] * h[2]) as usize);
    for k in 0..h[2] {
        for j in 0..h[1] {
            for i in 0..h[0] {
                let mut s = 0;
                for (dx, dy, dz) in (0..8).map(|c| (c & 1, (c >> 1) & 1, c >> 2)) {
                    let x = (2 * i + dx).min(d[0] - 1);
                    let y = (2 * j + dy).min(d[1] - 1);
                    let z = (2 * k + dz).min(d[2] - 1);
                    s += at(x, y, z);
                }
                out.push(((s + 4) / 8) as u16);
            }
        }
    }
    (out, h)
}

#[test]
fn every_level_holds_the_documented_means_and_its_index_the_bricks_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [37, 20, 29]; // odd edges on two axes, not multiples of the brick
    let v = voxels(dims, 5);
    let raw = write_raw(dir.path(), dims, &v);
    let target = dir.path().join("p.store");
    convert_file(&raw, &target, &opts(8, Levels::Auto));
    let store = Store::open(&target).unwrap();
    // 37x20x29 → 19x10x15 → 10x5x8: the first level inside one 8³ brick... is 5x3x4.
    assert_eq!(store.levels(), 4);
    let (mut want, mut d) = (v, dims);
    let (mut bytes, mut vals) = (Vec::new(), Vec::new());
    for l in 0..store.levels() {
        let level = store.level(l).unwrap();
        assert_eq!(level.dims(), d, "level {l}");
        let g = *level.grid();
        let p = g.padded();
        let a = g.apron as i64;
        for id in 0..g.len() as u32 {
            store.read_brick_f32(l, id, &mut bytes, &mut vals).unwrap();
            let e = level.entry(id);
            let (mn, mx) = vals
                .iter()
                .fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            assert_eq!((e.min, e.max), (mn, mx), "level {l} brick {id} range");
            // Every stored voxel, apron included, is the clamped voxel of the level.
            let o = g.origin(g.coords(id));
            for lz in 0..p {
                for ly in 0..p {
                    for lx in 0..p {
                        let c = |o: u64, l: usize, n: u64| {
                            (o as i64 - a + l as i64).clamp(0, n as i64 - 1) as u64
                        };
                        let (x, y, z) = (c(o[0], lx, d[0]), c(o[1], ly, d[1]), c(o[2], lz, d[2]));
                        let w = want[(x + d[0] * (y + d[1] * z)) as usize] as f32;
                        assert_eq!(vals[(lz * p + ly) * p + lx], w, "level {l} ({x},{y},{z})");
                    }
                }
            }
        }
        (want, d) = halve(&want, d);
    }
    assert!(store.verify().is_empty());
}

#[test]
fn store_bytes_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [45, 33, 70];
    let raw = write_raw(dir.path(), dims, &voxels(dims, 9));
    let mut stores = Vec::new();
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let target = dir.path().join(format!("t{threads}.store"));
        pool.install(|| convert_file(&raw, &target, &opts(8, Levels::Auto)));
        stores.push(std::fs::read(&target).unwrap());
    }
    assert!(stores.windows(2).all(|w| w[0] == w[1]));
    assert!(Store::open(&dir.path().join("t1.store")).unwrap().levels() > 1);
}

#[test]
fn add_levels_gives_the_bytes_of_converting_with_levels() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [40, 17, 35];
    let raw = write_raw(dir.path(), dims, &voxels(dims, 2));
    let with = dir.path().join("with.store");
    convert_file(&raw, &with, &opts(8, Levels::Extra(2)));
    let without = dir.path().join("without.store");
    convert_file(&raw, &without, &opts(8, Levels::Extra(0)));
    assert_eq!(Store::open(&without).unwrap().levels(), 1);
    add_levels(&without, Levels::Extra(2), 3, &|_, _| {}).unwrap();
    assert_eq!(
        std::fs::read(&with).unwrap(),
        std::fs::read(&without).unwrap()
    );
    // More levels than halving to one brick gives is an error, and leaves the store as it was.
    let before = std::fs::read(&without).unwrap();
    assert!(add_levels(&without, Levels::Extra(9), 3, &|_, _| {}).is_err());
    assert_eq!(std::fs::read(&without).unwrap(), before);
}

#[test]
fn a_version_1_store_opens_with_one_level_and_holds_its_volume() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    // Written by the converter before levels existed (format version 1, Hilbert layout).
    let store = Store::open(&fixtures.join("v1_21x18x13_u8_b8.store")).unwrap();
    let raw = std::fs::read(fixtures.join("v1_21x18x13_u8.raw")).unwrap();
    assert_eq!(
        u32::from_le_bytes(
            std::fs::read(store.path()).unwrap()[8..12]
                .try_into()
                .unwrap()
        ),
        1
    );
    assert_eq!(store.levels(), 1);
    assert_eq!(store.header().dtype, Dtype::U8);
    let g = *store.grid();
    let p = g.padded();
    let mut bytes = Vec::new();
    for id in 0..g.len() as u32 {
        store.read_brick_bytes(0, id, &mut bytes).unwrap();
        let r = g.voxel_range(g.coords(id));
        for z in r[2].0..r[2].1 {
            for y in r[1].0..r[1].1 {
                for x in r[0].0..r[0].1 {
                    let l = |v: u64, o: u64| (v - o + 1) as usize;
                    let got = bytes[(l(z, r[2].0) * p + l(y, r[1].0)) * p + l(x, r[0].0)];
                    assert_eq!(got, raw[(x + 21 * (y + 18 * z)) as usize]);
                }
            }
        }
    }
    // Adding levels to it works and keeps level 0's bricks.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("v1.store");
    std::fs::copy(store.path(), &copy).unwrap();
    add_levels(&copy, Levels::Auto, 3, &|_, _| {}).unwrap();
    let up = Store::open(&copy).unwrap();
    assert_eq!(up.levels(), 3);
    for id in 0..g.len() as u32 {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        store.read_brick_bytes(0, id, &mut a).unwrap();
        up.read_brick_bytes(0, id, &mut b).unwrap();
        assert_eq!(a, b);
    }
}

#[test]
fn the_cache_keeps_bricks_of_different_levels_apart() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [33, 30, 31];
    let raw = write_raw(dir.path(), dims, &voxels(dims, 4));
    let target = dir.path().join("c.store");
    convert_file(&raw, &target, &opts(8, Levels::Auto));
    let store = Store::open(&target).unwrap();
    let mut cache = pofvol_bricks::BrickCache::new(1 << 20);
    let b0 = cache.get(&store, 0).unwrap();
    let b1 = cache.get_level(&store, 1, 0).unwrap();
    assert!(cache.contains(0) && cache.contains_level(1, 0) && !cache.contains_level(2, 0));
    let (mut bytes, mut vals) = (Vec::new(), Vec::new());
    store.read_brick_f32(1, 0, &mut bytes, &mut vals).unwrap();
    let narrow = |b: &pofvol_bricks::Brick| match &b.voxels {
        pofvol_bricks::Voxels::Narrow { values, .. } => values.clone(),
        pofvol_bricks::Voxels::Wide(_) => unreachable!("u16 store"),
    };
    assert_eq!(
        narrow(&b1),
        vals.iter().map(|&v| v as u16).collect::<Vec<_>>()
    );
    assert_ne!(narrow(&b0), narrow(&b1));
    // A second lookup of each is a hit, not a decode of the other level's brick.
    cache.get_level(&store, 1, 0).unwrap();
    cache.get(&store, 0).unwrap();
    assert_eq!(cache.counters().hits, 2);
    assert_eq!(cache.counters().misses, 2);
}
