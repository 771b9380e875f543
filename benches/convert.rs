//! Converter throughput: `pofvol_bricks::convert` of a small page-cached raw
//! phantom (128³ u16, 4 MiB) into a store, without levels and with the automatic pyramid,
//! and the phantom bricked straight into a store (`synth`). Unit: `Throughput::Bytes` of
//! level-0 input voxels, so criterion reports MB/s of input on the global rayon pool (all
//! cores). The whole-machine figure against `zstd -T2 -3` is in the README (2 GiB input).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use pofvol::synth::PhantomSource;
use pofvol_bricks::{convert, open_source, ConvertOptions, Dtype, Levels, SourceOverrides};
use std::io::Write;
use std::path::Path;

/// Edge of the phantom: 128³ u16 = 4 MiB.
const EDGE: u64 = 128;

fn bench_convert(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let raw = dir
        .path()
        .join(format!("phantom_{EDGE}x{EDGE}x{EDGE}_uint16.raw"));
    {
        let mut src = PhantomSource::new([EDGE; 3], Dtype::U16, 1).expect("phantom");
        let sb = (EDGE * EDGE * 2) as usize;
        let mut f = std::fs::File::create(&raw).expect("raw file");
        let mut buf = vec![0u8; sb];
        for _ in 0..EDGE {
            pofvol_bricks::VolumeSource::read_slices(&mut src, &mut buf).expect("phantom slice");
            f.write_all(&buf).expect("write raw");
        }
    }
    let bytes = EDGE.pow(3) * 2;
    let target = dir.path().join("bench.store");
    let mut g = c.benchmark_group("converter");
    g.throughput(Throughput::Bytes(bytes));
    g.sample_size(10);
    for (label, levels) in [("levels0", Levels::Extra(0)), ("auto", Levels::Auto)] {
        let opts = ConvertOptions {
            levels,
            ..ConvertOptions::default()
        };
        g.bench_with_input(BenchmarkId::new("raw_u16_128", label), &opts, |b, opts| {
            b.iter(|| {
                let mut src = open_source(&raw, &SourceOverrides::default()).expect("open");
                convert(src.as_mut(), &raw, &target, opts, &|_, _| {}).expect("convert")
            })
        });
        g.bench_with_input(
            BenchmarkId::new("synth_u16_128", label),
            &opts,
            |b, opts| {
                b.iter(|| {
                    let mut src = PhantomSource::new([EDGE; 3], Dtype::U16, 1).expect("phantom");
                    convert(&mut src, Path::new("synth"), &target, opts, &|_, _| {}).expect("synth")
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench_convert);
criterion_main!(benches);
