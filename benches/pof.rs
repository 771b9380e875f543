//! POF precompute throughput.
//!
//! `precompute/<encoding>_s<subdiv>/<views>`: one `pof::precompute` of every brick that is
//! non-empty under some basis, all bases, on a rayon pool of 2 threads, including writing the
//! POF file. Unit: `Throughput::Elements` = non-empty bricks × sample views, so criterion
//! reports brick-views/s (one brick, one view, all bases — the unit; goal ≥ 200,000/s).
//! Encodings table and poly, sub-footprints per side (subdiv) 1 and 2.
//!
//! Views: 12×12 by default, since a 36×36 precompute of cthead takes minutes per run at the
//! current speed; set `POFVOL_BENCH_POF_VIEWS=36x36` for the paper's grid. The rate is close to
//! linear in views, apart from a fixed per-brick cost that a small grid over-weights.
//!
//! Data: `../shared/data/cthead_256x256x113_uint16.raw` (spacing 1 1 2) with
//! `../shared/peers/tf/cthead.json`, relative to `CARGO_MANIFEST_DIR`; without them a 128³ u16
//! phantom with the demo's TF. The store (bricks of 16) is made once, outside the timed loop, in
//! a temporary folder. Bytes stored per brick are printed after each configuration.

mod common;

use common::scene;
use criterion::{
    criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use pofvol::pof::{precompute, Encoding, PofOptions, PofSummary, ViewGrid};

/// Threads of the precompute pool.
const THREADS: usize = 2;

fn bench_precompute(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (label, store, tf) = scene(tmp.path());
    let pool = common::pool(THREADS);
    let out = tmp.path().join("scene.pof");
    let views = common::views_from_env("POFVOL_BENCH_POF_VIEWS");
    let run = |encoding, subdiv, views| {
        let opts = PofOptions {
            views,
            encoding,
            sets: false,
            subdiv,
        };
        pool.install(|| precompute(&store, &tf, opts, &out, &|_, _| {}))
            .expect("precompute")
    };
    // Which bricks get a POF does not depend on the views: count them on a tiny grid.
    let tiny = ViewGrid {
        n_theta: 2,
        n_phi: 2,
    };
    let bricks = run(Encoding::Table, 1, tiny).bricks;
    eprintln!(
        "pof bench: {label}, {bricks} bricks with a POF of {}, views {}x{}, {THREADS} threads",
        store.grid().len(),
        views.n_theta,
        views.n_phi
    );

    let mut group = c.benchmark_group(format!("precompute_{label}"));
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    group.throughput(Throughput::Elements((bricks * views.len()) as u64));
    for (encoding, name) in [(Encoding::Table, "table"), (Encoding::Poly, "poly")] {
        for subdiv in [1, 2] {
            let mut last: Option<PofSummary> = None;
            let id = BenchmarkId::new(
                format!("{name}_s{subdiv}"),
                format!("{}x{}", views.n_theta, views.n_phi),
            );
            group.bench_function(id, |b| b.iter(|| last = Some(run(encoding, subdiv, views))));
            if let Some(s) = last {
                eprintln!(
                    "pof bench: {name} subdiv {subdiv}: {} bytes, {:.0} bytes per brick",
                    s.bytes,
                    s.bytes as f64 / s.bricks.max(1) as f64
                );
            }
        }
    }
    group.finish();
}

criterion_group!(benches, bench_precompute);
criterion_main!(benches);
