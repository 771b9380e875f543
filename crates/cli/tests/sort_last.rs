//! Sort-last frames over several processes, the processes run as threads here (the MPI
//! launch is `tests/mpi.sh`): the image equals the one-process image within float
//! reassociation for any number of processes, ortho and perspective, with and without POF
//! culling, recasts included; the same number of processes gives the same bits every run;
//! every process casts only its own bricks, each visible brick once; a process's error
//! ends every process's frame, naming it.

mod common;

use common::*;
use pofvol::camera::{Camera, Projection};
use pofvol::distributed::exchange::{round, Transport};
use pofvol::distributed::split::Split;
use pofvol::pof::{self, Encoding, PofOptions, PofStore, ViewGrid};
use pofvol::render::{CasterKind, CullMode, FrameSettings, Renderer};
use pofvol::sort_last_frame::{render_sort_last, SortLastFrame};
use pofvol::tf::TfFamily;
use pofvol_bricks::{Curve, Store};
use std::path::Path;
use std::sync::{Arc, Barrier, Mutex};

/// Processes as threads: a gather and a broadcast through shared slots and a barrier.
struct Threads {
    rank: usize,
    shared: Arc<Shared>,
}

struct Shared {
    n: usize,
    barrier: Barrier,
    slots: Mutex<Vec<Vec<u8>>>,
    bcast: Mutex<Vec<u8>>,
}

impl Transport for Threads {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.shared.n
    }
    fn gather(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        self.shared.slots.lock().unwrap()[self.rank] = mine.to_vec();
        self.shared.barrier.wait();
        let all = if self.rank == 0 {
            self.shared.slots.lock().unwrap().clone()
        } else {
            Vec::new()
        };
        self.shared.barrier.wait();
        all
    }
    fn broadcast(&self, root: &[u8]) -> Vec<u8> {
        if self.rank == 0 {
            *self.shared.bcast.lock().unwrap() = root.to_vec();
        }
        self.shared.barrier.wait();
        let got = self.shared.bcast.lock().unwrap().clone();
        self.shared.barrier.wait();
        got
    }
}

/// Runs `f` as `n` processes (threads), each with its transport; their results in order.
fn as_processes<T: Send>(n: usize, f: impl Fn(&Threads) -> T + Sync) -> Vec<T> {
    let shared = Arc::new(Shared {
        n,
        barrier: Barrier::new(n),
        slots: Mutex::new(vec![Vec::new(); n]),
        bcast: Mutex::new(Vec::new()),
    });
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..n)
            .map(|rank| {
                let t = Threads {
                    rank,
                    shared: shared.clone(),
                };
                let f = &f;
                s.spawn(move || f(&t))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

fn settings(cull: CullMode) -> FrameSettings {
    FrameSettings {
        cull,
        caster: CasterKind::Simd,
        // Small batches: many rounds, bricks skipped behind pixels stopped by earlier ones.
        prefetch: 3,
        ..FrameSettings::plain()
    }
}

/// Every process's renderer of `store` (its own store handle and caches, as on a node).
fn renderers(n: usize, store: &Path, tf: &TfFamily, pofs: &Path) -> Vec<Renderer> {
    (0..n)
        .map(|_| {
            let s = Arc::new(Store::open(store).unwrap());
            let p = PofStore::open(pofs, &s, tf).unwrap();
            Renderer::new(s, tf, Some(p), 64 << 20, 2, Curve::Hilbert)
        })
        .collect()
}

/// One sort-last frame over `renderers.len()` processes: process 0's result.
fn sort_last(renderers: &[Renderer], cam: &Camera, k: &[f64], s: &FrameSettings) -> SortLastFrame {
    let n = renderers.len();
    let split = Split::new(renderers[0].store(), n, Curve::Hilbert);
    let mut out = as_processes(n, |t| {
        render_sort_last(&renderers[t.rank], t, &split, cam, k, s).map_err(|e| e.line().to_string())
    });
    out.swap_remove(0).unwrap()
}

fn blob_scene(dir: &Path) -> (std::path::PathBuf, TfFamily, std::path::PathBuf) {
    let store = analytic_store(dir, [45, 38, 50], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let pofs = dir.join("v.pof");
    let opts = PofOptions {
        views: ViewGrid {
            n_theta: 12,
            n_phi: 12,
        },
        encoding: Encoding::Table,
        sets: false,
        subdiv: 2,
    };
    let s = Store::open(&store).unwrap();
    with_threads(2, || pof::precompute(&s, &tf, opts, &pofs, &|_, _| {})).unwrap();
    (store, tf, pofs)
}

#[test]
fn sort_last_images_equal_the_one_process_image() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf, pofs) = blob_scene(dir.path());
    let one = &renderers(1, &store, &tf, &pofs)[0];
    // Bone-heavy weights: opaque cores, so that whole footprints stop and bricks behind
    // them are skipped.
    let k = [1.0, 20.0];
    let mut recasts = 0;
    // Fragments sent and bricks cast by several processes: a process's consecutive bricks
    // go in one fragment.
    let (mut fragments, mut owned) = (0, 0);
    let mut skipped = 0;
    for (theta, phi, proj) in [
        (70.0, -50.0, Projection::Ortho),
        (0.0, 0.0, Projection::Ortho),
        (115.0, 200.0, Projection::Perspective { fov: 40.0 }),
    ] {
        let cam = Camera::new(theta, phi, proj, one.extent(), 90, 70).unwrap();
        for cull in [CullMode::None, CullMode::Pof] {
            let s = settings(cull);
            let (want, one_stats) = one.render(&cam, &k, &s).unwrap();
            for n in [1, 2, 3, 4] {
                let rs = renderers(n, &store, &tf, &pofs);
                let got = sort_last(&rs, &cam, &k, &s);
                let img = got.image.as_ref().unwrap();
                let d = max_abs(img, &want);
                if n == 1 {
                    assert!(
                        same_bits(img, &want),
                        "one process alone: the one-process frame"
                    );
                }
                assert!(
                    d <= 1e-5,
                    "({theta}, {phi}) {proj:?} {cull:?}, {n} processes: max abs {d}"
                );
                // Each visible brick cast once, by its owner alone.
                let cast: usize = got.ranks.iter().map(|r| r.bricks_cast).sum();
                assert_eq!(cast, got.stats.bricks_visible);
                assert_eq!(
                    got.stats.bricks_visible + got.stats.bricks_terminated,
                    one_stats.bricks_visible + one_stats.bricks_terminated,
                    "the same visible list as one process"
                );
                assert_eq!(got.ranks.len(), n);
                if n > 1 {
                    assert!(got.ranks.iter().all(|r| r.bricks_cast < cast), "split");
                }
                recasts += got.ranks.iter().map(|r| r.recast_pixels).sum::<u64>();
                if n > 1 {
                    fragments += got.ranks.iter().map(|r| r.fragments).sum::<u64>();
                    owned += cast as u64;
                }
                skipped += got.stats.bricks_terminated;
                // The same bits again, warm caches and all.
                let again = sort_last(&rs, &cam, &k, &s);
                assert!(
                    same_bits(img, again.image.as_ref().unwrap()),
                    "{n} processes: other bits on a second run"
                );
            }
        }
    }
    assert!(
        recasts > 0,
        "no ray stopped inside a fragment: termination untested"
    );
    assert!(
        fragments < owned,
        "no process cast consecutive bricks into one fragment: {fragments} of {owned}"
    );
    assert!(
        skipped > 0,
        "no brick skipped behind stopped pixels: untested"
    );
}

#[test]
fn a_process_error_ends_every_process_naming_it() {
    let got = as_processes(3, |t| {
        let mine = if t.rank() == 2 {
            Err(pofvol::error::Error::new(
                "store.bin",
                "cannot read brick 7",
            ))
        } else {
            Ok(vec![1, 2, 3])
        };
        round(t, mine, |all| Ok(vec![all.len() as u8])).map_err(|e| e.line().to_string())
    });
    for g in &got {
        assert_eq!(
            g.as_ref().unwrap_err(),
            "rank 2: store.bin: cannot read brick 7"
        );
    }
    let ok = as_processes(3, |t| {
        round(t, Ok(vec![t.rank() as u8]), |all| Ok(all.concat())).unwrap()
    });
    assert!(ok.iter().all(|r| r == &vec![0, 1, 2]));
}

/// A scene's frame over processes (`Scene::render_ranks`) reports as the contract's MPI
/// stats: complete figures (the imbalance across processes filled in), one `rank_stats`
/// entry per process, the warm frames' times, stages and bytes, and the culling that ran
/// where it is not the one asked for (feedback is POF culling across processes).
#[test]
fn a_ranks_frame_reports_complete_stats_and_the_culling_that_ran() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _, pofs) = blob_scene(dir.path());
    let tf_path = dir.path().join("blob.json");
    std::fs::write(&tf_path, BLOB_TF).unwrap();
    let open = |cull| {
        pofvol::scene::RenderSettings {
            size: (60, 50),
            cull: Some(cull),
            pof: Some(pofs.clone()),
            threads: 2,
            ..pofvol::scene::RenderSettings::new(&store, &tf_path)
        }
        .open()
        .unwrap()
    };
    for (n, cull, ran) in [
        (3, CullMode::Feedback, "pof"),
        (3, CullMode::None, "none"),
        (1, CullMode::Feedback, "feedback"),
    ] {
        let scenes: Vec<_> = (0..n).map(|_| open(cull)).collect();
        let split = Split::new(scenes[0].renderer.store(), n, Curve::Hilbert);
        let mut out = as_processes(n, |t| {
            let f = scenes[t.rank]
                .render_ranks(t, &split, 2)
                .map_err(|e| e.line());
            let f = f.unwrap();
            let mut v = f.to_json();
            f.cull.add_to(&mut v);
            v
        });
        let v = out.swap_remove(0);
        let what = format!("{n} processes, {cull:?}");
        assert_eq!(v["ranks"], n, "{what}");
        assert_eq!(v["rank_stats"].as_array().unwrap().len(), n, "{what}");
        assert_eq!(v["warm_rank_stats"].as_array().unwrap().len(), n, "{what}");
        assert_eq!(v["cull"], ran, "{what}");
        let requested = (ran != cull.name()).then_some(cull.name());
        assert_eq!(v["cull_requested"].as_str(), requested, "{what}");
        assert_eq!(v["frames"], 2, "{what}");
        assert_eq!(v["warm_bytes_read"].as_array().unwrap().len(), 2, "{what}");
        assert_eq!(v["ms_first"], v["ms_total"], "{what}");
        let stages: Vec<&str> = v["warm_stages"]
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        assert_eq!(
            stages,
            ["ms_order", "ms_cull", "ms_io", "ms_raycast", "ms_composite"],
            "{what}"
        );
        // Complete: the imbalance is the processes' (or the one process's workers')
        // largest sample count over their mean.
        let w: Vec<f64> = v["worker_samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let mean = w.iter().sum::<f64>() / w.len() as f64;
        assert!(mean > 0.0, "{what}: nothing sampled");
        let want = w.iter().copied().fold(0.0, f64::max) / mean;
        let got = v["imbalance"].as_f64().unwrap();
        assert!(
            (got - want).abs() < 1e-12,
            "{what}: imbalance {got}, want {want}"
        );
    }
}
