//! Ray-casting throughput of each caster.
//!
//! `frame512_<dataset>/<caster>/<N>t`: one warm 512×512 orthographic frame (front view,
//! θ = 90°, φ = −90°) at step 0.5, no culling, with the SIMD or the scalar caster, on a rayon
//! pool of N = 1 or 2 threads with a renderer of N workers. Unit: `Throughput::Elements` =
//! the samples the frame's rays passed, `FrameStats::samples + samples_skipped` (read or
//! skipped in transparent cells: what `samples` counted before skips were counted apart), so
//! criterion reports samples/s comparable with earlier runs; SIMD/scalar and 2-vs-1-thread
//! ratios are ratios of these rates (same scene, same sample count).
//!
//! "Warm": each renderer has a 1 GiB cache and renders the frame once before timing, so every
//! brick is decoded and held; the timed loop is casting plus per-frame set-up.
//!
//! Data: `../shared/data/cthead_256x256x113_uint16.raw` (spacing 1 1 2) with
//! `../shared/peers/tf/cthead.json`, relative to `CARGO_MANIFEST_DIR`; without them a 128³ u16
//! phantom with the demo's TF. The store (bricks of 16) is made once in a temporary folder.

mod common;

use common::scene;
use criterion::{
    criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use pofvol::render::{CasterKind, CullMode, FrameSettings, Renderer};
use pofvol_bricks::Curve;
use std::sync::Arc;

/// Image edge in pixels.
const SIZE: usize = 512;

/// Decoded-brick cache of each renderer: holds every brick of the scene.
const CACHE_BYTES: usize = 1 << 30;

fn bench_frames(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (label, store, tf) = scene(tmp.path());
    let store = Arc::new(store);
    let k = tf.weights.clone();
    let mut group = c.benchmark_group(format!("frame512_{label}"));
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    for threads in [1, 2] {
        let pool = common::pool(threads);
        let renderer = Renderer::new(
            store.clone(),
            &tf,
            None,
            CACHE_BYTES,
            threads,
            Curve::Hilbert,
        );
        let camera = common::front_camera(renderer.extent(), SIZE);
        for (caster, name) in [(CasterKind::Simd, "simd"), (CasterKind::Scalar, "scalar")] {
            let settings = FrameSettings {
                step: 0.5,
                cull: CullMode::None,
                caster,
                ..FrameSettings::plain()
            };
            let frame = || {
                pool.install(|| renderer.render(&camera, &k, &settings))
                    .expect("render")
            };
            // Warm the cache; the sample count is the same for every frame of this scene.
            let (_, stats) = frame();
            group.throughput(Throughput::Elements(stats.samples + stats.samples_skipped));
            group.bench_function(BenchmarkId::new(name, format!("{threads}t")), |b| {
                b.iter(frame)
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_frames);
criterion_main!(benches);
