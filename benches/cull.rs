//! POF culling: what the culling pass costs and what it saves the frame.
//!
//! - `cull_pass_<dataset>/pof`: the culling pass alone, i.e. `FrameStats::ms_cull` of frames
//!   rendered with `cull: Pof` (criterion `iter_custom` adds up that time, not the whole
//!   frame). Unit: `Throughput::Elements` = bricks the pass tests (non-empty, on screen), so
//!   criterion reports bricks tested per second. Each timed iteration renders a whole frame,
//!   so this group takes about (measurement time / ms_cull) frames of wall time.
//! - `frame512_<dataset>/{pof,none}`: whole warm frames with `cull: Pof` and `cull: None`.
//!   Unit: `Throughput::Elements` = pixels (512²), so the rates compare like frame rates.
//!
//! Scene: 512×512 orthographic front view (θ = 90°, φ = −90°), step 0.5, threshold 0.95,
//! combine bound, SIMD caster, 2 threads (a rayon pool of 2 and a renderer of 2 workers), a
//! 1 GiB cache warmed by one frame of each mode before timing. Before the benches it prints
//! the mean `ms_cull` share of `ms_total` and how many bricks the POFs cull.
//!
//! POFs: table encoding, subdiv 2, 12×12 views by default (culls almost the same bricks as
//! 36×36 on cthead while keeping set-up short); `POFVOL_BENCH_CULL_VIEWS=36x36` for the
//! default grid. Data: `../shared/data/cthead_256x256x113_uint16.raw` (spacing 1 1 2) with
//! `../shared/peers/tf/cthead.json`, relative to `CARGO_MANIFEST_DIR`; without them a 128³ u16
//! phantom with the demo's TF. Store and POFs are made once in a temporary folder.

mod common;

use common::scene;
use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use pofvol::pof::{precompute, Encoding, PofOptions, PofStore};
use pofvol::render::{CasterKind, CullMode, FrameSettings, Renderer};
use pofvol_bricks::Curve;
use std::sync::Arc;
use std::time::Duration;

/// Image edge in pixels.
const SIZE: usize = 512;

/// Render threads (and POF precompute threads).
const THREADS: usize = 2;

/// Decoded-brick cache: holds every brick of the scene.
const CACHE_BYTES: usize = 1 << 30;

/// Frames averaged for the printed `ms_cull` share.
const SHARE_FRAMES: usize = 5;

fn bench_cull(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (label, store, tf) = scene(tmp.path());
    let pool = common::pool(THREADS);
    let pof_path = tmp.path().join("scene.pof");
    let views = common::views_from_env("POFVOL_BENCH_CULL_VIEWS");
    let opts = PofOptions {
        views,
        encoding: Encoding::Table,
        sets: false,
        subdiv: 2,
    };
    pool.install(|| precompute(&store, &tf, opts, &pof_path, &|_, _| {}))
        .expect("precompute");
    let pofs = PofStore::open(&pof_path, &store, &tf).expect("open POFs");
    let store = Arc::new(store);
    let renderer = Renderer::new(store, &tf, Some(pofs), CACHE_BYTES, THREADS, Curve::Hilbert);
    let camera = common::front_camera(renderer.extent(), SIZE);
    let k = tf.weights.clone();
    let settings = |cull| FrameSettings {
        step: 0.5,
        cull,
        threshold: 0.95,
        caster: CasterKind::Simd,
        ..FrameSettings::plain()
    };
    let (pof, none) = (settings(CullMode::Pof), settings(CullMode::None));
    let frame = |s: &FrameSettings| {
        pool.install(|| renderer.render(&camera, &k, s))
            .expect("render")
            .1
    };

    // Warm the cache with both modes, then report the share of the culling pass.
    frame(&none);
    let tested = {
        let s = frame(&pof);
        (s.bricks_visible + s.bricks_culled) as u64
    };
    for (s, name) in [(&pof, "pof"), (&none, "none")] {
        let (mut cull, mut total) = (0.0, 0.0);
        let mut last = None;
        for _ in 0..SHARE_FRAMES {
            let st = frame(s);
            cull += st.ms_cull;
            total += st.ms_total;
            last = Some(st);
        }
        let st = last.expect("frames");
        eprintln!(
            "cull bench: {label} {}x{} POFs, cull {name}: ms_cull {:.3} of ms_total {:.2} \
             ({:.2}%), bricks visible {} culled {} empty {}, samples {}",
            views.n_theta,
            views.n_phi,
            cull / SHARE_FRAMES as f64,
            total / SHARE_FRAMES as f64,
            100.0 * cull / total,
            st.bricks_visible,
            st.bricks_culled,
            st.bricks_empty,
            st.samples
        );
    }

    let mut group = c.benchmark_group(format!("cull_pass_{label}"));
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.throughput(Throughput::Elements(tested));
    group.bench_function("pof", |b| {
        b.iter_custom(|iters| {
            let ms: f64 = (0..iters).map(|_| frame(&pof).ms_cull).sum();
            Duration::from_secs_f64(ms / 1e3)
        })
    });
    group.finish();

    let mut group = c.benchmark_group(format!("frame512_{label}"));
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.throughput(Throughput::Elements((SIZE * SIZE) as u64));
    group.bench_function("pof", |b| b.iter(|| frame(&pof)));
    group.bench_function("none", |b| b.iter(|| frame(&none)));
    group.finish();
}

criterion_group!(benches, bench_cull);
criterion_main!(benches);
