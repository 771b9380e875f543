//! The level of detail's TF-aware refinement (`--lod-tolerance`): a refined cut is still a
//! partition of the volume in a valid front-to-back order, it refines only where the TF
//! bends inside a brick's values, and it brings the image closer to full resolution.

mod common;

use common::*;
use pofvol::camera::{Camera, Projection};
use pofvol::image::compare;
use pofvol::lod::{cut, drawn_box, refine_cut, LevelBrick, Lod};
use pofvol::lod_tolerance::{refine_by_tf, SubtreeRanges, Tolerance};
use pofvol::pof::{Encoding, PofOptions, ViewGrid};
use pofvol::render::{CullMode, FrameSettings, Renderer};
use pofvol::tf::{BasisTables, TableAxis, TfFamily};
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

/// Splitting bricks of an orthographic auto cut by any rule (and by `refine_by_tf`'s) (here, a hash of the brick)
/// leaves a partition of the volume (every level-0 brick under exactly one drawn brick, no
/// crack, no double) in a valid front-to-back order (no brick after one it lies in front
/// of along the rays).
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
    let (mut mixed, mut tf_refined, mut tf_mixed) = (0, 0, 0);
    for (t, p) in [(60.0, 30.0), (120.0, 200.0), (90.0, 0.0), (10.0, 300.0)] {
        let cam: Camera = camera(&r, t, p, Projection::Ortho, 24, 24);
        let plain = cut(&store, &cam, r.spacing(), Lod::Auto { pixels: 2.0 }).unwrap();
        assert!(plain.iter().all(|b| b.level >= 2), "auto must start coarse");
        let mut split =
            |b: LevelBrick| Ok(!(b.id.wrapping_mul(2654435761) ^ b.level as u32).is_multiple_of(3));
        let refined = refine_cut(&store, &cam, r.spacing(), plain, &mut split).unwrap();
        let levels: std::collections::BTreeSet<u8> = refined.iter().map(|b| b.level).collect();
        mixed += usize::from(levels.len() > 2);
        assert_partition_front_to_back(&store, &r, &cam, &refined, &format!("({t},{p}) hash"));
        // The TF- and view-aware rule itself (`refine_by_tf`, silhouettes included).
        let plain = cut(&store, &cam, r.spacing(), Lod::Auto { pixels: 2.0 }).unwrap();
        let plain_len = plain.len();
        let by_tf = refine_by_tf(
            &store,
            &ranges,
            &cam,
            r.spacing(),
            &tables,
            &tf.weights,
            Tolerance {
                bend: 0.0,
                silhouette: 0.6,
            },
            plain,
        )
        .unwrap();
        let levels: std::collections::BTreeSet<u8> = by_tf.iter().map(|b| b.level).collect();
        eprintln!("({t},{p}) by TF: levels {levels:?}");
        tf_refined += usize::from(by_tf.len() > plain_len);
        tf_mixed += usize::from(levels.len() > 2);
        assert_partition_front_to_back(&store, &r, &cam, &by_tf, &format!("({t},{p}) by TF"));
    }
    assert!(
        mixed >= 3,
        "the cuts must mix three levels or more ({mixed} did)"
    );
    // By TF: a bending brick refines one level below auto's, a silhouette further.
    assert!(
        tf_refined == 4 && tf_mixed == 4,
        "by TF: {tf_refined} cuts refined, {tf_mixed} mixed three levels"
    );
}

/// The ortho auto cut of a 64³ store at 64² with 4-pixel voxels (level 2), and the store.
fn coarse_scene(dir: &std::path::Path) -> (std::path::PathBuf, Store) {
    let path = analytic_store(dir, [64, 64, 64], 8, blobs);
    let store = Store::open(&path).unwrap();
    assert!(store.levels() >= 4);
    (path, store)
}

/// A TF linear over the data's range (and one constant there) refines nothing; a narrow
/// band refines exactly the bricks whose values reach into it (and some do), and no brick
/// whose values lie wholly outside it.
#[test]
fn refinement_follows_where_the_tf_bends() {
    let dir = tempfile::tempdir().unwrap();
    let (path, store) = coarse_scene(dir.path());
    let axis = TableAxis::for_store(store.header());
    let ranges = SubtreeRanges::new(&store).unwrap();
    let refine = |tf: &str, tolerance: f64| {
        let tf = TfFamily::parse(tf).unwrap();
        let r = renderer(&path, &tf, None, 1);
        let cam = camera(&r, 60.0, 30.0, Projection::Ortho, 64, 64);
        let plain = cut(&store, &cam, r.spacing(), Lod::Auto { pixels: 4.0 }).unwrap();
        let tables = BasisTables::new(&tf, axis);
        let refined = refine_by_tf(
            &store,
            &ranges,
            &cam,
            r.spacing(),
            &tables,
            &tf.weights,
            Tolerance::new(tolerance),
            plain.clone(),
        )
        .unwrap();
        (plain, refined)
    };
    for tf in [
        r#"{"bases": [{"opacity": [[0, 0.02], [255, 0.02]]}]}"#,
        r#"{"bases": [{"opacity": [[0, 0.0], [255, 0.02]]}]}"#,
    ] {
        let (plain, refined) = refine(tf, 0.01);
        assert!(plain.iter().all(|b| b.level == 2));
        assert_eq!(plain, refined, "{tf}: a linear TF refined");
    }
    let (plain, refined) = refine(
        r#"{"bases": [{"opacity": [[100, 0.0], [110, 0.3], [120, 0.0]]}]}"#,
        0.01,
    );
    let finer = refined.iter().filter(|b| b.level < 2).count();
    assert!(finer > 0, "the band refined nothing");
    // No level-2 brick the refinement kept straddles the band's peak (there its opacity
    // leaves the chord by about the peak); every one it split reaches into the band (its
    // range with the bricks under it meets (100, 120)).
    let kept: std::collections::HashSet<u32> = refined
        .iter()
        .filter(|b| b.level == 2)
        .map(|b| b.id)
        .collect();
    let mut split = 0;
    for b in &plain {
        let (lo, hi) = ranges.of(*b);
        if kept.contains(&b.id) {
            assert!(!(lo < 105.0 && hi > 115.0), "{b:?} {lo}..{hi} kept coarse");
        } else {
            split += 1;
            assert!(
                hi > 100.0 && lo < 120.0,
                "{b:?} {lo}..{hi} split though it misses the band"
            );
        }
    }
    assert!(
        split > 0 && split < plain.len(),
        "split {split} of {}",
        plain.len()
    );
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

/// On the shell scene, with a tolerance the image of the coarse auto cut comes closer to full
/// resolution by several dB, while the bricks of medium alone stay coarse; a tolerance of 0
/// comes as close or closer.
#[test]
fn a_tolerance_brings_auto_closer_to_full_resolution() {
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
            (compare(&full, &img).unwrap().psnr, stats.level_bricks)
        };
        let ((plain, l_plain), (loose, l_loose), (tight, _)) =
            (psnr(None), psnr(Some(0.1)), psnr(Some(0.0)));
        eprintln!(
            "({t},{p}): auto {plain:.1} dB {l_plain:?}, E 0.1 {loose:.1} {l_loose:?}, E 0 {tight:.1}"
        );
        assert!(l_plain[2] > 0 && l_plain[0] == 0, "auto draws level 2");
        // The shell lies in a visible medium, not against empty space: no brick of it is a
        // silhouette, so it refines one level below auto's, and no further.
        assert!(
            l_loose[1] > 0 && l_loose[2] > 0 && l_loose[0] == 0,
            "E 0.1 must refine the shell one level and keep the medium coarse: {l_loose:?}"
        );
        assert!(
            loose > plain + 6.0,
            "E 0.1: {loose} dB against auto's {plain}"
        );
        assert!(
            tight >= loose - 0.5,
            "E 0: {tight} dB against E 0.1's {loose}"
        );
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
            lod_tolerance: Some(0.1),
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

/// A ball of soft tissue (60) with a bright skin (to ~200, 2.4 voxels thick) in air (0),
/// 64³ in bricks of 4 (levels 0 … 4), under a TF empty over the air, flat over the tissue
/// and steep at the skin; the ball's centre and radius.
fn ball_scene(dir: &std::path::Path) -> (std::path::PathBuf, TfFamily, [f64; 3], f64) {
    let (centre, radius) = ([31.0, 33.0, 32.0], 20.0);
    let path = analytic_store(dir, [64, 64, 64], 4, move |x, y, z| {
        let r =
            ((x - centre[0]).powi(2) + (y - centre[1]).powi(2) + (z - centre[2]).powi(2)).sqrt();
        60.0 * (0.5 - 0.5 * ((r - radius) / 0.8).tanh())
            + 140.0 * (-((r - radius) / 1.2).powi(2)).exp()
    });
    let tf = TfFamily::parse(
        r#"{"bases": [{"opacity": [[0, 0], [30, 0], [40, 0.02], [120, 0.02], [150, 0.6], [255, 0.6]]}]}"#,
    )
    .unwrap();
    (path, tf, centre, radius)
}

/// The silhouette rule is view-dependent: on the ball, from auto's level 2 every skin brick
/// refines one level, and only bricks along the outline (their direction from the ball's
/// centre nearly square to the view) go on to level 0, while skin bricks facing the view
/// stay at level 1; turning the view moves which bricks reach level 0.
#[test]
fn only_the_outline_refines_to_full_resolution() {
    let dir = tempfile::tempdir().unwrap();
    let (path, tf, centre, _) = ball_scene(dir.path());
    let store = Store::open(&path).unwrap();
    let ranges = SubtreeRanges::new(&store).unwrap();
    let tables = BasisTables::new(&tf, TableAxis::for_store(store.header()));
    let r = renderer(&path, &tf, None, 1);
    let centre = glam::DVec3::from_array(centre) * r.spacing();
    let mut fine_sets = Vec::new();
    for (t, p) in [(90.0, 0.0), (90.0, 90.0), (30.0, 45.0)] {
        let cam = camera(&r, t, p, Projection::Ortho, 64, 64);
        let plain = cut(&store, &cam, r.spacing(), Lod::Auto { pixels: 4.0 }).unwrap();
        assert!(plain.iter().all(|b| b.level == 2), "auto must draw level 2");
        let refined = refine_by_tf(
            &store,
            &ranges,
            &cam,
            r.spacing(),
            &tables,
            &tf.weights,
            Tolerance::new(0.0),
            plain,
        )
        .unwrap();
        let v = cam.view_dir_at(centre);
        // |cos| between the view and a brick's direction from the ball's centre.
        let facing = |b: &LevelBrick| {
            let l = b.level as usize;
            let bx = drawn_box(&store, l, store.level_grid(l).coords(b.id));
            let c = glam::DVec3::new(bx[0].0 + bx[0].1, bx[1].0 + bx[1].1, bx[2].0 + bx[2].1)
                * 0.5
                * r.spacing();
            (c - centre).normalize().dot(v).abs()
        };
        let skin = |b: &LevelBrick| {
            let (lo, hi) = ranges.of(*b);
            lo < 120.0 && hi > 150.0
        };
        let fine: Vec<&LevelBrick> = refined.iter().filter(|b| b.level == 0).collect();
        let worst = fine.iter().map(|b| facing(b)).fold(0f64, f64::max);
        let facing_skin = refined
            .iter()
            .filter(|b| b.level == 1 && skin(b) && facing(b) > 0.9)
            .count();
        eprintln!(
            "({t},{p}): {} level 0 (largest |cos| {worst:.2}), {facing_skin} facing skin bricks at level 1, levels {:?}",
            fine.len(),
            [0, 1, 2].map(|l| refined.iter().filter(|b| b.level == l).count())
        );
        assert!(!fine.is_empty(), "({t},{p}): the outline did not refine");
        assert!(
            worst < 0.75,
            "({t},{p}): a brick facing the view (|cos| {worst:.2}) refined to level 0"
        );
        assert!(
            facing_skin > 0,
            "({t},{p}): no skin brick facing the view stayed at level 1"
        );
        assert!(
            refined.iter().all(|b| b.level < 2 || !skin(b)),
            "({t},{p}): a skin brick stayed at auto's level"
        );
        fine_sets.push(
            fine.iter()
                .map(|b| b.id)
                .collect::<std::collections::BTreeSet<u32>>(),
        );
    }
    for i in 0..fine_sets.len() {
        for j in 0..fine_sets.len() {
            if i != j {
                assert!(
                    fine_sets[i].difference(&fine_sets[j]).count() > 0,
                    "views {i} and {j}: the level-0 bricks did not move with the view"
                );
            }
        }
    }
}
