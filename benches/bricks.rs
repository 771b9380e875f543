//! Brick store throughput: encode, decode and read a brick.
//!
//! - `decode/<dataset>_<dtype>/b<B>`: `Store::read_brick_bytes` over every brick of a store,
//!   on one core (the bench thread, no pool), for brick sizes 16 and 32. Unit:
//!   `Throughput::Bytes` of decoded voxels in the stored type, apron included (the bytes zstd
//!   writes), so criterion reports GB/s decoded per core.
//! - `decode_f32/<dataset>_<dtype>/b16`: the same with `Store::read_brick_f32` (decode +
//!   widening to f32, what a cache miss costs). Unit: bytes of decoded stored-type voxels.
//! - `convert/phantom_512x512x512_u16`: `pofvol_bricks::convert` of a 256 MiB raw phantom file
//!   (page-cached) into a store, on the global rayon pool (all cores). Unit: `Throughput::Bytes`
//!   of input voxels, i.e. MB/s of input.
//!
//! Data: every volume of `../shared/data/` (relative to `CARGO_MANIFEST_DIR`) that is present;
//! without any, a generated 128³ phantom in u16 and u8. Stores are made once, outside the
//! timed loops, in a temporary folder.
//!
//! Not measured: one zstd frame per brick against one frame per run of consecutive bricks.
//! That experiment needs the `zstd` crate, which `pofvol-bricks` does not re-export and which
//! is not a dependency of this crate, so the comparison is left out here.

use criterion::{
    black_box, criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use pofvol::synth::PhantomSource;
use pofvol_bricks::{
    convert, open_source, ConvertOptions, Dtype, SourceOverrides, Store, VolumeSource,
};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The real datasets: file name, label, spacing.
const DATASETS: &[(&str, &str, [f64; 3])] = &[
    ("cthead_256x256x113_uint16.raw", "cthead", [1.0, 1.0, 2.0]),
    ("headsq_64x64x93_uint16.raw", "headsq", [3.2, 3.2, 1.5]),
    ("tooth_103x94x161_uint16.raw", "tooth", [1.0, 1.0, 1.0]),
    (
        "lidc_chest_256x256x133_uint8.raw.gz",
        "lidc_chest",
        [1.40625, 1.40625, 2.5],
    ),
    ("engine_256x256x128_uint8.raw.gz", "engine", [1.0, 1.0, 1.0]),
    ("bonsai_256x256x256_uint8.raw.gz", "bonsai", [1.0, 1.0, 1.0]),
];

/// Brick sizes the decode benches compare.
const BRICKS: [u32; 2] = [16, 32];

/// Edge of the convert phantom: 512³ u16 = 256 MiB of input.
const CONVERT_EDGE: u64 = 512;

fn shared_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data")
}

/// A volume to decode: where its stores come from.
enum Input {
    File { path: PathBuf, spacing: [f64; 3] },
    Phantom { edge: u64, dtype: Dtype },
}

/// Real datasets that are present, else two phantoms.
fn inputs() -> Vec<(String, Input)> {
    let dir = shared_data();
    let mut out: Vec<(String, Input)> = DATASETS
        .iter()
        .filter_map(|&(file, label, spacing)| {
            let path = dir.join(file);
            let dtype = if file.contains("uint16") { "u16" } else { "u8" };
            path.is_file()
                .then(|| (format!("{label}_{dtype}"), Input::File { path, spacing }))
        })
        .collect();
    if out.is_empty() {
        eprintln!("bricks bench: no data in {}, using phantoms", dir.display());
        for (dtype, name) in [(Dtype::U16, "u16"), (Dtype::U8, "u8")] {
            out.push((
                format!("phantom128_{name}"),
                Input::Phantom { edge: 128, dtype },
            ));
        }
    }
    out
}

/// Converts `input` into a store at `target` with bricks of `brick`.
fn make_store(input: &Input, target: &Path, brick: u32) -> Store {
    let opts = ConvertOptions {
        brick,
        ..ConvertOptions::default()
    };
    let quiet = |_: u64, _: u64| {};
    match input {
        Input::File { path, spacing } => {
            let over = SourceOverrides {
                spacing: Some(*spacing),
                ..SourceOverrides::default()
            };
            let mut src = open_source(path, &over).expect("open dataset");
            convert(&mut *src, path, target, &opts, &quiet).expect("convert dataset");
        }
        Input::Phantom { edge, dtype } => {
            let mut src = PhantomSource::new([*edge; 3], *dtype, 1).expect("phantom");
            convert(&mut src, Path::new("synth"), target, &opts, &quiet).expect("convert phantom");
        }
    }
    Store::open(target).expect("open store")
}

fn decode(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let inputs = inputs();
    let mut group = c.benchmark_group("decode");
    for (label, input) in &inputs {
        for brick in BRICKS {
            let store = make_store(input, &tmp.path().join(format!("{label}-b{brick}")), brick);
            let n = store.grid().len() as u32;
            group.throughput(Throughput::Bytes(store.brick_bytes() as u64 * n as u64));
            let mut buf = Vec::with_capacity(store.brick_bytes());
            group.bench_function(BenchmarkId::new(label.as_str(), format!("b{brick}")), |b| {
                b.iter(|| {
                    for id in 0..n {
                        store.read_brick_bytes(0, id, &mut buf).expect("decode");
                        black_box(&buf);
                    }
                })
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("decode_f32");
    for (label, input) in &inputs {
        let store = make_store(input, &tmp.path().join(format!("{label}-f32")), 16);
        let n = store.grid().len() as u32;
        group.throughput(Throughput::Bytes(store.brick_bytes() as u64 * n as u64));
        let (mut raw, mut vals) = (Vec::new(), Vec::new());
        group.bench_function(BenchmarkId::new(label.as_str(), "b16"), |b| {
            b.iter(|| {
                for id in 0..n {
                    store
                        .read_brick_f32(0, id, &mut raw, &mut vals)
                        .expect("decode");
                    black_box(&vals);
                }
            })
        });
    }
    group.finish();
}

fn convert_phantom(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let e = CONVERT_EDGE;
    let raw = tmp.path().join(format!("phantom_{e}x{e}x{e}_uint16.raw"));
    let mut src = PhantomSource::new([e; 3], Dtype::U16, 1).expect("phantom");
    let bytes = src.info().volume_bytes().expect("size");
    {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&raw).expect("create raw"));
        let slab = 16usize;
        let mut buf = vec![0u8; slab * src.info().slice_bytes().expect("size") as usize];
        for _ in 0..e as usize / slab {
            src.read_slices(&mut buf).expect("phantom slices");
            f.write_all(&buf).expect("write raw");
        }
        f.flush().expect("write raw");
    }
    let target = tmp.path().join("phantom.store");
    let opts = ConvertOptions::default();
    let mut group = c.benchmark_group("convert");
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.throughput(Throughput::Bytes(bytes));
    group.bench_function(format!("phantom_{e}x{e}x{e}_u16"), |b| {
        b.iter(|| {
            let mut s = open_source(&raw, &SourceOverrides::default()).expect("open raw");
            convert(&mut *s, &raw, &target, &opts, &|_, _| {}).expect("convert")
        })
    });
    group.finish();
}

criterion_group!(benches, decode, convert_phantom);
criterion_main!(benches);
