//! The automatic level's error bound (`lod::refine_by_error`, `--lod-tolerance`): a refined
//! cut is still a partition of the volume in a valid front-to-back order; a brick is drawn
//! finer exactly where its estimate exceeds the tolerance; raising the tolerance never draws
//! a brick finer; the bound brings auto's image closer to full resolution; POF culling stays
//! within 1 − T on the refined cuts.

mod common;

use common::*;
use pofvol::camera::{Camera, Projection};
use pofvol::image::compare;
use pofvol::lod::{
    cut, drawn_box, estimate, refine_by_error, refine_cut, LevelBrick, Lod, SubtreeRanges,
};
use pofvol::pof::{Encoding, PofOptions, ViewGrid};
use pofvol::render::{CullMode, FrameSettings, Renderer};
use pofvol::tf::{BasisTables, Bend, TableAxis, TfFamily};
use pofvol_bricks::{Curve, Store};

/// Level-0 bricks each brick of `cut` covers, counted: a partition covers each exactly once.
fn coverage(store: &Store, cut: &[LevelBrick]) -> Vec<u32> {
    let g0 = store.grid();
    let mut n = vec![0u32; g0.len()];
    for b in cut {
        let l = b.level as u32;
        let c = store.level_grid(l as usize).coords(b.id);
        let lo = c.map(|x| x << l);
        let hi = [0, 1, 2].map(|a| ((c[a] + 1) << l).min(g0.counts[a]));
        for z in lo[2]..hi[2] {
            for y in lo[1]..hi[1] {
                for x in lo[0]..hi[0] {
                    n[g0.id([x, y, z]) as usize] += 1;
                }
            }
        }
    }
    n
}

/// Whether some ray along `dir` meets box `b` before box `a` (interiors): then `b` must not
/// come after `a` in a front-to-back order. With boxes as [lo, hi] per axis: whether the
/// open ray t·dir, t > 0, meets the interior of a − b = [a.lo − b.hi, a.hi − b.lo].
fn in_front(b: &[(f64, f64, bool); 3], a: &[(f64, f64, bool); 3], dir: [f64; 3]) -> bool {
    let (mut t0, mut t1) = (0f64, f64::INFINITY);
    for k in 0..3 {
        let (lo, hi) = (a[k].0 - b[k].1, a[k].1 - b[k].0);
        if dir[k].abs() < 1e-12 {
            if !(lo < 0.0 && 0.0 < hi) {
                return false;
            }
            continue;
        }
        let (u, v) = ((lo / dir[k]), (hi / dir[k]));
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    t0 < t1 - 1e-9
}

/// Asserts that `refined` is a partition of the volume (every level-0 brick under exactly
/// one drawn brick) in a valid front-to-back order for the orthographic `cam` (no brick
/// after one it lies in front of along the rays).
fn assert_partition_front_to_back(
    store: &Store,
    r: &Renderer,
    cam: &Camera,
    refined: &[LevelBrick],
    what: &str,
) {
    let n = coverage(store, refined);
    assert!(
        n.iter().all(|&k| k == 1),
        "{what}: level-0 bricks covered {:?} times",
        n.iter().filter(|&&k| k != 1).collect::<Vec<_>>()
    );
    let dir = (-cam.d * r.spacing()).to_array();
    let boxes: Vec<_> = refined
        .iter()
        .map(|b| {
            let l = b.level as usize;
            drawn_box(store, l, store.level_grid(l).coords(b.id))
        })
        .collect();
    for i in 0..boxes.len() {
        for j in i + 1..boxes.len() {
            assert!(
                !in_front(&boxes[j], &boxes[i], dir),
                "{what}: {:?} drawn after {:?}, which it lies in front of",
                refined[j],
                refined[i]
            );
        }
    }
}

/// Refined cuts (by a hashed rule and by the error bound) are partitions of the volume in a
/// valid front-to-back order (no crack, no double, no brick after one it lies in front of
/// along the rays).
#[test]
fn refined_cuts_partition_the_volume_front_to_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = analytic_store(dir.path(), [61, 47, 70], 8, blobs);
    let store = Store::open(&path).unwrap();
    assert!(store.levels() >= 4, "levels: {}", store.levels());
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let r = renderer(&path, &tf, None, 1);
    let ranges = SubtreeRanges::new(&store).unwrap();
    let tables = BasisTables::new(&tf, TableAxis::for_store(store.header()));
    let (mut mixed, mut bound_mixed) = (0, 0);
    for (t, p) in [(60.0, 30.0), (120.0, 200.0), (90.0, 0.0), (10.0, 300.0)] {
        let cam: Camera = camera(&r, t, p, Projection::Ortho, 24, 24);
        let plain = cut(&store, &cam, r.spacing(), Lod::Auto { pixels: 2.0 }).unwrap();
        assert!(plain.iter().all(|b| b.level >= 2), "auto must start coarse");
        let mut split =
            |b: LevelBrick| Ok(!(b.id.wrapping_mul(2654435761) ^ b.level as u32).is_multiple_of(3));
        let refined = refine_cut(&store, &cam, r.spacing(), plain.clone(), &mut split).unwrap();
        let levels: std::collections::BTreeSet<u8> = refined.iter().map(|b| b.level).collect();
        mixed += usize::from(levels.len() > 2);
        assert_partition_front_to_back(&store, &r, &cam, &refined, &format!("({t},{p}) hash"));
        let (bound, _) = refine_by_error(
            &store,
            &ranges,
            &cam,
            r.spacing(),
            tables.member(&tf.weights),
            0.05,
            plain,
        )
        .unwrap();
        let levels: std::collections::BTreeSet<u8> = bound.iter().map(|b| b.level).collect();
        bound_mixed += usize::from(levels.len() > 1);
        assert_partition_front_to_back(&store, &r, &cam, &bound, &format!("({t},{p}) bound"));
    }
    assert!(
        mixed >= 3,
        "the cuts must mix three levels or more ({mixed} did)"
    );
    assert!(bound_mixed >= 1, "the bound never mixed levels");
}

/// The pixel cut of `tf` on the coarse scene (level 2 at 64² with 4-pixel voxels) and that
/// cut refined by the error bound at `tolerance`, with the largest estimate kept.
fn bound_cuts(
    path: &std::path::Path,
    store: &Store,
    ranges: &SubtreeRanges,
    tf: &TfFamily,
    tolerance: f64,
) -> (Vec<LevelBrick>, Vec<LevelBrick>, f64) {
    let r = renderer(path, tf, None, 1);
    let cam = camera(&r, 60.0, 30.0, Projection::Ortho, 64, 64);
    let plain = cut(store, &cam, r.spacing(), Lod::Auto { pixels: 4.0 }).unwrap();
    let tables = BasisTables::new(tf, TableAxis::for_store(store.header()));
    let (refined, largest) = refine_by_error(
        store,
        ranges,
        &cam,
        r.spacing(),
        tables.member(&tf.weights),
        tolerance,
        plain.clone(),
    )
    .unwrap();
    (plain, refined, largest)
}

/// The rule against its estimate: a TF constant over the data refines nothing (estimate 0);
/// under a narrow band every brick the bound splits has an estimate above the tolerance,
/// every brick it keeps above level 0 one at most the tolerance (and the largest of those is
/// the reported estimate), and bricks whose values miss the band stay coarse.
#[test]
fn a_brick_whose_estimate_exceeds_the_tolerance_is_drawn_finer() {
    let dir = tempfile::tempdir().unwrap();
    let (path, store) = coarse_scene(dir.path());
    let ranges = SubtreeRanges::new(&store).unwrap();
    let flat = TfFamily::parse(r#"{"bases": [{"opacity": [[0, 0.02], [255, 0.02]]}]}"#).unwrap();
    let (plain, refined, largest) = bound_cuts(&path, &store, &ranges, &flat, 0.0);
    assert!(plain.iter().all(|b| b.level == 2));
    assert_eq!(plain, refined, "a constant TF refined");
    assert_eq!(largest, 0.0);

    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[100, 0.0], [110, 0.3], [120, 0.0]]}]}"#)
        .unwrap();
    let tables = BasisTables::new(&tf, TableAxis::for_store(store.header()));
    let r = renderer(&path, &tf, None, 1);
    let voxel = r.spacing().min_element();
    let bends: Vec<Bend> = (0..store.levels())
        .map(|l| Bend::new(tables.member(&tf.weights), voxel * (1u64 << l) as f64))
        .collect();
    let est = |b: &LevelBrick| estimate(&ranges, &bends[b.level as usize], *b);
    let tolerance = 0.05;
    let (plain, refined, largest) = bound_cuts(&path, &store, &ranges, &tf, tolerance);
    let kept: std::collections::HashSet<(u8, u32)> =
        refined.iter().map(|b| (b.level, b.id)).collect();
    let mut split = 0;
    for b in &plain {
        let (lo, hi) = ranges.of(*b);
        if kept.contains(&(b.level, b.id)) {
            let empty = tables.member(&tf.weights).empty(lo, hi);
            assert!(
                empty || est(b) <= tolerance as f32,
                "{b:?} kept at {}",
                est(b)
            );
        } else {
            split += 1;
            assert!(est(b) > tolerance as f32, "{b:?} split at {}", est(b));
            assert!(hi > 100.0 && lo < 120.0, "{b:?} {lo}..{hi} misses the band");
        }
    }
    let mut kept_largest = 0f32;
    for b in refined.iter().filter(|b| b.level > 0) {
        let (lo, hi) = ranges.of(*b);
        if !tables.member(&tf.weights).empty(lo, hi) {
            assert!(est(b) <= tolerance as f32, "{b:?} drawn at {}", est(b));
            kept_largest = kept_largest.max(est(b));
        }
    }
    assert_eq!(largest, kept_largest as f64, "the reported estimate");
    assert!(
        split > 0 && split < plain.len(),
        "split {split} of {}",
        plain.len()
    );
    assert!(
        refined.iter().any(|b| b.level == 0),
        "nothing reached level 0"
    );
}

/// Raising the tolerance never draws a level-0 region finer: per level-0 brick, the level
/// drawn over it never falls as the tolerance rises (and it does rise somewhere), under a
/// ramp TF whose estimates differ from brick to brick.
#[test]
fn raising_the_tolerance_never_draws_finer() {
    let dir = tempfile::tempdir().unwrap();
    let (path, store) = coarse_scene(dir.path());
    let ranges = SubtreeRanges::new(&store).unwrap();
    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[0, 0.0], [255, 0.1]]}]}"#).unwrap();
    let g0 = store.grid();
    let drawn_level = |cut: &[LevelBrick]| {
        let mut at = vec![u8::MAX; g0.len()];
        for b in cut {
            let l = b.level as u32;
            let c = store.level_grid(l as usize).coords(b.id);
            for z in (c[2] << l)..((c[2] + 1) << l).min(g0.counts[2]) {
                for y in (c[1] << l)..((c[1] + 1) << l).min(g0.counts[1]) {
                    for x in (c[0] << l)..((c[0] + 1) << l).min(g0.counts[0]) {
                        at[g0.id([x, y, z]) as usize] = b.level;
                    }
                }
            }
        }
        at
    };
    // Tolerances between each two of the pixel cut's distinct estimates, so that every
    // step changes some decision.
    let tables = BasisTables::new(&tf, TableAxis::for_store(store.header()));
    let r = renderer(&path, &tf, None, 1);
    let voxel = r.spacing().min_element();
    let bend2 = Bend::new(tables.member(&tf.weights), voxel * 4.0);
    let (plain, _, _) = bound_cuts(&path, &store, &ranges, &tf, 1.0);
    let mut est: Vec<f32> = plain
        .iter()
        .filter(|b| {
            let (lo, hi) = ranges.of(**b);
            !tables.member(&tf.weights).empty(lo, hi)
        })
        .map(|b| estimate(&ranges, &bend2, *b))
        .collect();
    est.sort_by(f32::total_cmp);
    est.dedup();
    assert!(est.len() >= 4, "estimates {est:?}");
    let mut tolerances = vec![0.0];
    tolerances.extend(est.windows(2).map(|w| (w[0] as f64 + w[1] as f64) / 2.0));
    tolerances.push(1.0);
    let mut last: Option<Vec<u8>> = None;
    let mut rose = false;
    for t in tolerances {
        let (_, refined, _) = bound_cuts(&path, &store, &ranges, &tf, t);
        let at = drawn_level(&refined);
        if let Some(prev) = &last {
            for (i, (&a, &p)) in at.iter().zip(prev).enumerate() {
                assert!(
                    a >= p,
                    "tolerance {t}: level-0 brick {i} drawn at {a} < {p}"
                );
            }
            rose |= at != *prev;
        }
        last = Some(at);
    }
    assert!(rose, "no tolerance changed the cut");
}

/// The ortho auto cut of a 64³ store at 64² with 4-pixel voxels (level 2), and the store.
fn coarse_scene(dir: &std::path::Path) -> (std::path::PathBuf, Store) {
    let path = analytic_store(dir, [64, 64, 64], 8, blobs);
    let store = Store::open(&path).unwrap();
    assert!(store.levels() >= 4);
    (path, store)
}

/// A thin bright shell (values to ~200, 2.4 voxels thick) in a soft medium (40…80), brick 4
/// (levels 0 … 4), under a TF flat over the medium and steep at the shell (coarse means thin
/// the shell below the steep part).
fn shell_scene(dir: &std::path::Path) -> (std::path::PathBuf, TfFamily) {
    let path = analytic_store(dir, [64, 64, 64], 4, |x, y, z| {
        let r = ((x - 30.0).powi(2) + (y - 34.0).powi(2) + (z - 31.0).powi(2)).sqrt();
        60.0 + 20.0 * (x * 0.4).sin() * (y * 0.3).cos()
            + 140.0 * (-((r - 17.0) / 1.2).powi(2)).exp()
    });
    let tf = TfFamily::parse(
        r#"{"bases": [{"opacity": [[0, 0.02], [120, 0.02], [150, 0.6], [255, 0.6]],
            "color": [[0, 0.2, 0.4, 1.0], [120, 0.2, 0.4, 1.0], [150, 1.0, 0.9, 0.8], [255, 1.0, 0.9, 0.8]]}]}"#,
    )
    .unwrap();
    (path, tf)
}

/// On the shell scene a bound of 0.3 brings auto's image closer to full resolution than
/// the pixel cut alone (`--lod-tolerance 1`, which bounds nothing) by several dB, while
/// bricks of the medium alone (a TF flat over it) stay coarse; the stats report the levels
/// and an estimate within the tolerance. The default bounds nothing: it is the pixel cut.
#[test]
fn the_bound_brings_auto_closer_to_full_resolution() {
    let dir = tempfile::tempdir().unwrap();
    let (path, tf) = shell_scene(dir.path());
    let r = renderer(&path, &tf, None, 2);
    for (t, p) in [(60.0, 30.0), (100.0, 250.0)] {
        let cam = camera(&r, t, p, Projection::Ortho, 64, 64);
        let s = |lod, lod_tolerance| FrameSettings {
            cull: CullMode::None,
            lod,
            lod_tolerance,
            ..FrameSettings::plain()
        };
        let auto = Lod::Auto { pixels: 4.0 };
        let full = render(&r, &cam, &tf.weights, &s(Lod::Level(0), None));
        let psnr = |tolerance| {
            let (img, stats) = r.render(&cam, &tf.weights, &s(auto, tolerance)).unwrap();
            let finest = stats.level_bricks.iter().position(|&n| n > 0);
            assert_eq!(
                Some(stats.level),
                finest,
                "the level stat: the finest drawn"
            );
            (
                compare(&full, &img).unwrap().psnr,
                stats.level_bricks,
                stats.lod_error,
            )
        };
        let ((plain, l_plain, _), (bound, l_bound, e_bound)) = (psnr(Some(1.0)), psnr(Some(0.3)));
        let (default, l_default, _) = psnr(None);
        assert!(
            default == plain && l_default == l_plain,
            "the default bounds nothing: the pixel cut"
        );
        eprintln!("({t},{p}): pixel cut {plain:.1} dB {l_plain:?}, bound {bound:.1} {l_bound:?}");
        assert!(
            l_plain[2] > 0 && l_plain[0] == 0,
            "the pixel cut draws level 2"
        );
        assert!(
            l_bound[0] > 0 && l_bound[2] > 0,
            "the bound must refine the shell and keep the medium coarse: {l_bound:?}"
        );
        assert!(bound > plain + 6.0, "bound: {bound} dB against {plain}");
        assert!(e_bound <= 0.3, "estimate {e_bound}");
    }
}

/// POF culling with every level's POFs stays within 1 − T of the unculled image on cuts the
/// TF refined (levels mixed in orthographic views), and culls.
#[test]
fn pof_culling_stays_within_the_threshold_on_refined_cuts() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = shell_scene(dir.path());
    // Denser than the shell scene's TF, so that the shell hides what lies behind it.
    let tf = TfFamily::parse(
        r#"{"bases": [{"opacity": [[0, 0.08], [120, 0.08], [150, 0.95], [255, 0.95]]}]}"#,
    )
    .unwrap();
    let store = std::sync::Arc::new(Store::open(&path).unwrap());
    let opts = PofOptions {
        views: ViewGrid {
            n_theta: 16,
            n_phi: 16,
        },
        encoding: Encoding::Table,
        sets: false,
        subdiv: 2,
    };
    let base = dir.path().join("s.pof");
    let mut pofs = level_pofs(&store, &tf, opts, &base, 0..store.levels());
    let level0 = pofs.remove(0);
    let r = Renderer::new(store.clone(), &tf, level0, 64 << 20, 2, Curve::Hilbert)
        .with_level_pofs(pofs);
    let threshold = 0.9;
    let (mut worst, mut culled, mut mixed) = (0f32, 0, 0);
    for (t, p) in [(60.0, 30.0), (100.0, 250.0), (20.0, 140.0)] {
        let cam = camera(&r, t, p, Projection::Ortho, 64, 64);
        let s = |cull| FrameSettings {
            cull,
            threshold,
            lod: Lod::Auto { pixels: 4.0 },
            lod_tolerance: Some(0.05),
            ..FrameSettings::plain()
        };
        let (none, _) = r.render(&cam, &tf.weights, &s(CullMode::None)).unwrap();
        let (img, st) = r.render(&cam, &tf.weights, &s(CullMode::Pof)).unwrap();
        worst = worst.max(max_abs(&none, &img));
        culled += st.bricks_culled_pof;
        mixed += usize::from(st.level_bricks.iter().filter(|&&n| n > 0).count() > 1);
    }
    eprintln!("refined cuts: max change {worst:.4}, culled {culled}, mixed {mixed}");
    assert_eq!(mixed, 3, "every cut must mix levels");
    assert!(culled > 0, "level POFs culled nothing");
    assert!(
        worst <= (1.0 - threshold) as f32 + 2.0 / 255.0,
        "culling changed a pixel by {worst}"
    );
}

/// `--lod-tolerance` beside a forced level is an error naming the flag: exit 2, one line,
/// no image.
#[test]
fn a_tolerance_beside_a_forced_level_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [24, 24, 24], 8, blobs);
    let tf = dir.path().join("tf.json");
    std::fs::write(&tf, BLOB_TF).unwrap();
    let out = dir.path().join("x.png");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_pofvol"))
        .args([
            "render",
            store.to_str().unwrap(),
            "--tf",
            tf.to_str().unwrap(),
        ])
        .args([
            "--size",
            "16x16",
            "--lod",
            "1",
            "--lod-tolerance",
            "0.1",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--lod-tolerance") && err.trim().lines().count() == 1,
        "{err}"
    );
    assert!(!out.exists());
}
