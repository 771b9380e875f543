//! POFs are conservative, and culling with them changes no pixel by more than 1 − T.
//!
//! These tests draw random off-grid views and compare the POF's claim with the optical
//! depth the renderer really accumulates — the quantity culling relies on — ray by ray.

mod common;

use common::*;
use glam::DVec3;
use pofvol::camera::Projection;
use pofvol::lod::Lod;
use pofvol::pof::{self, Combine, Encoding, PofOptions, PofStore, PofWeighting, ViewGrid};
use pofvol::raycast::{Sampler, VoxelData};
use pofvol::rays::slab;
use pofvol::render::{CasterKind, CullMode, FrameSettings, Renderer};
use pofvol::tf::{BasisTables, TableAxis, TfFamily};
use pofvol_bricks::{Curve, Store};
use std::path::Path;
use std::sync::Arc;

fn precompute(store: &Path, tf: &TfFamily, encoding: Encoding, out: &Path) -> PofStore {
    let s = Store::open(store).unwrap();
    let opts = PofOptions {
        views: ViewGrid {
            n_theta: 36,
            n_phi: 36,
        },
        encoding,
        sets: true,
        subdiv: 2,
    };
    with_threads(2, || pof::precompute(&s, tf, opts, out, &|_, _| {})).unwrap();
    PofStore::open(out, &s, tf).unwrap()
}

/// Counts rays where a POF claims more optical depth than the renderer accumulates.
fn violations(store_path: &Path, tf: &TfFamily, pofs: &PofStore, seed: u64) -> (usize, usize, f64) {
    let store = Store::open(store_path).unwrap();
    let g = *store.grid();
    let spacing = DVec3::from_array(store.header().spacing);
    let tables = BasisTables::new(tf, TableAxis::for_store(store.header()));
    let mut rng = Rng(seed);
    let ones = vec![1.0; tf.bases.len()];
    let ids: Vec<u32> = (0..g.len() as u32)
        .filter(|&id| {
            let e = store.entry(id).unwrap();
            !tables.member(&ones).empty(e.min, e.max)
        })
        .collect();
    let (mut raw, mut vals) = (Vec::new(), Vec::new());
    let mut near = pof::PofCursor::default();
    let (mut bad, mut checked, mut claimed) = (0, 0, 0.0);
    for _ in 0..120 {
        let id = ids[(rng.next_u64() % ids.len() as u64) as usize];
        store.read_brick_f32(0, id, &mut raw, &mut vals).unwrap();
        let c = g.coords(id);
        let ob = g.owned_box(c);
        let o = g.origin(c);
        let block = Sampler {
            data: VoxelData::Wide(&vals),
            size: [g.padded(); 3],
            place: pofvol::sampler::BrickPlacement {
                base: [0, 1, 2].map(|a| o[a] as f32 - g.apron as f32),
                scale: 1.0,
                apron: g.apron as i32,
                lo: [0, 1, 2].map(|a| ob[a].0 as f32),
                hi: [0, 1, 2].map(|a| ob[a].1 as f32),
                hi_inclusive: [0, 1, 2].map(|a| ob[a].2),
            },
            occupied: &[],
            cells: 1,
        };
        let lo = DVec3::new(ob[0].0, ob[1].0, ob[2].0) * spacing;
        let hi = DVec3::new(ob[0].1, ob[1].1, ob[2].1) * spacing;
        for _ in 0..3 {
            // Random weights, random off-grid view, random sample phase.
            let k: Vec<f64> = (0..tf.bases.len()).map(|_| 0.2 + 3.0 * rng.f64()).collect();
            let (t, p) = rng.view();
            let (t, p) = (t.to_radians(), p.to_radians());
            let d = DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
            let delta = 0.5 * spacing.min_element();
            let table = tables.member(&k).combine(delta);
            for combine in [Combine::Bound] {
                // With the floor from the brick's value range, as the culling pass uses it
                // (it also credits rays too short for the POF itself).
                let e = store.entry(id).unwrap();
                let bound = pofs
                    .bound(id, PofWeighting { k: &k, combine }, d, lo, hi, &mut near)
                    .unwrap()
                    .with_floor(table.min_sample_depth(e.min, e.max), delta as f32);
                let (right, up) = pof::views::view_frame(d);
                let center = (lo + hi) * 0.5;
                let r = (hi - lo).length() * 0.5;
                for _ in 0..40 {
                    let (u, v) = ((rng.f64() * 2.0 - 1.0) * r, (rng.f64() * 2.0 - 1.0) * r);
                    // Drawn for every ray, so that which rays are drawn does not depend on
                    // what the POFs claim.
                    let phase = rng.f64();
                    let origin = center + right * u + up * v + d * (r + 1.0);
                    let dir = -d;
                    let Some((t0, t1)) = slab(origin, dir, lo, hi) else {
                        continue;
                    };
                    let chord = (t1 - t0) as f32;
                    let credit =
                        bound.credit(origin.as_vec3(), dir.as_vec3(), chord, delta as f32) as f64;
                    if credit <= 0.0 {
                        continue;
                    }
                    // The renderer's own optical depth on this line: its samples in the
                    // brick, through its own per-sample transmittance table.
                    let mut depth = 0f64;
                    let n0 = (t0 / delta).floor() as i64 - 1;
                    let n1 = (t1 / delta).ceil() as i64 + 1;
                    for n in n0..=n1 {
                        let q = (origin + dir * ((n as f64 + phase) * delta)) / spacing;
                        let q = [q.x as f32, q.y as f32, q.z as f32];
                        if block.owns(q) {
                            depth -= (table.lookup(block.sample(q))[0] as f64).ln();
                        }
                    }
                    checked += 1;
                    claimed += credit / depth.max(1e-12);
                    if credit > depth * (1.0 + 1e-4) + 1e-5 {
                        bad += 1;
                        if bad <= 3 {
                            eprintln!("brick {id} view ({:.1},{:.1}) ray ({u:.2},{v:.2}) chord {chord:.2}: claims {credit:.4}, has {depth:.4}", t.to_degrees(), p.to_degrees());
                        }
                    }
                }
            }
        }
    }
    (bad, checked, claimed / checked.max(1) as f64)
}

#[test]
fn pofs_stay_conservative_across_file_slabs() {
    // The chest CT has more non-empty bricks than one slab of the POF file (1024), so
    // lookups cross slab boundaries of the view-major layout.
    let dir = tempfile::tempdir().unwrap();
    let Some(data) = data_dir() else { return };
    let store = dir.path().join("chest.store");
    convert(
        &data.join("lidc_chest_256x256x133_uint8.raw.gz"),
        &store,
        16,
        Some([1.40625, 1.40625, 2.5]),
    );
    let tf = TfFamily::parse(
        r#"{ "bases": [
            { "opacity": [[8, 0.0], [20, 0.03], [50, 0.03], [60, 0.0]] },
            { "opacity": [[150, 0.0], [200, 0.6], [255, 0.8]] } ] }"#,
    )
    .unwrap();
    let pofs = precompute(&store, &tf, Encoding::Table, &dir.path().join("c.pof"));
    let (bad, checked, tight) = violations(&store, &tf, &pofs, 17);
    eprintln!("chest: {bad} violations in {checked} rays; mean claim/actual {tight:.3}");
    assert!(checked > 20, "too few rays with a claim ({checked})");
    assert_eq!(bad, 0);
}

#[test]
fn pofs_never_claim_more_than_the_renderer_accumulates() {
    let dir = tempfile::tempdir().unwrap();
    let Some(store) = cthead(dir.path()) else {
        return;
    };
    let tf = cthead_tf();
    for encoding in [Encoding::Table, Encoding::Poly] {
        let pofs = precompute(&store, &tf, encoding, &dir.path().join("ct.pof"));
        let (bad, checked, tight) = violations(&store, &tf, &pofs, 5);
        eprintln!("{encoding:?}: {bad} violations in {checked} rays with a claim; mean claim/actual {tight:.3}");
        assert!(
            checked > 500,
            "too few rays with a claim ({checked}) to mean anything"
        );
        assert_eq!(bad, 0, "{encoding:?}: {bad} of {checked} rays over-claimed");
    }
}

/// What `culling_error` found: the largest pixel change beyond what its threshold allows,
/// and the bricks each mode culled, summed over the views.
struct CullingError {
    /// max over frames of (|culled − unculled| − (1 − T)); ≤ 2/255 is within the bound.
    excess: f32,
    /// Largest change of any pixel.
    worst: f32,
    pof: usize,
    feedback: usize,
    exact: usize,
}

/// Culled against unculled, POF and feedback culling, at random thresholds and lookaheads:
/// no pixel may move by more than 1 − T (+2/255 rounding).
fn culling_error(
    store: &Path,
    tf: &TfFamily,
    pof: &Path,
    views: usize,
    weights: &[Vec<f64>],
    seed: u64,
) -> CullingError {
    let r = renderer(store, tf, Some(pof), 2);
    let mut rng = Rng(seed);
    let mut e = CullingError {
        excess: f32::MIN,
        worst: 0.0,
        pof: 0,
        feedback: 0,
        exact: 0,
    };
    for v in 0..views {
        let (t, p) = rng.view();
        let proj = if v % 2 == 0 {
            Projection::Ortho
        } else {
            Projection::Perspective { fov: 30.0 }
        };
        let cam = camera(&r, t, p, proj, 128, 128);
        for k in weights {
            // T in [0.8, 0.99] (where 1 − T is a tight bound); batches of 1 to 40 bricks.
            let threshold = 0.8 + 0.19 * rng.f64();
            let prefetch = 1 + (rng.f64() * 40.0) as usize;
            let s = |cull| FrameSettings {
                cull,
                threshold,
                prefetch,
                caster: CasterKind::Simd,
                ..FrameSettings::plain()
            };
            let (none, _) = r.render(&cam, k, &s(CullMode::None)).unwrap();
            let (pofimg, st) = r.render(&cam, k, &s(CullMode::Pof)).unwrap();
            let (fbimg, fb) = r.render(&cam, k, &s(CullMode::Feedback)).unwrap();
            let (_, ex) = r.render(&cam, k, &s(CullMode::Exact)).unwrap();
            for img in [&pofimg, &fbimg] {
                let d = max_abs(&none, img);
                e.worst = e.worst.max(d);
                e.excess = e.excess.max(d - (1.0 - threshold as f32));
                assert!(
                    img.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())),
                    "k {k:?}: non-finite pixels"
                );
            }
            e.pof += st.bricks_culled_pof;
            e.feedback += fb.bricks_culled_pof + fb.bricks_culled_feedback;
            e.exact += ex.bricks_culled;
        }
    }
    e
}

#[test]
fn pof_culling_changes_no_pixel_beyond_the_threshold_on_real_ct() {
    let dir = tempfile::tempdir().unwrap();
    let Some(store) = cthead(dir.path()) else {
        return;
    };
    let tf = cthead_tf();
    let pof_path = dir.path().join("ct.pof");
    precompute(&store, &tf, Encoding::Table, &pof_path);
    let mut rng = Rng(99);
    let mut weights: Vec<Vec<f64>> = (0..2)
        .map(|_| vec![0.3 + 3.0 * rng.f64(), 0.3 + 3.0 * rng.f64()])
        .collect();
    // The extremes of equation 3: images stay finite and culling stays within 1 − T.
    weights.push(vec![1e4, 1e4]);
    weights.push(vec![1e-4, 1e4]);
    weights.push(vec![1e-4, 1e-4]);
    let e = culling_error(&store, &tf, &pof_path, 4, &weights, 3);
    eprintln!(
        "max pixel change {:.4} (beyond 1 − T: {:.4}); culled: POF {}, feedback {}, exact {}",
        e.worst, e.excess, e.pof, e.feedback, e.exact
    );
    assert!(
        e.excess <= 2.0 / 255.0,
        "culling changed a pixel by {} more than 1 − T",
        e.excess
    );
    assert!(e.pof > 0, "POF culling culled nothing");
    assert!(e.feedback > e.pof, "feedback culled no more than POFs");
}

#[test]
fn pof_culling_matches_the_oracle_on_an_opaque_block() {
    // A solid occluder: per-brick minima are tight, so POF culling should cull (nearly)
    // everything the exact oracle does.
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [64, 64, 64], 16, |x, y, z| {
        150.0 + 40.0 * ((x * 0.2).sin() * (y * 0.3).cos() * (z * 0.1).sin())
    });
    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[100, 0.3], [255, 0.3]]}]}"#).unwrap();
    let pof_path = dir.path().join("b.pof");
    precompute(&store, &tf, Encoding::Table, &pof_path);
    let e = culling_error(&store, &tf, &pof_path, 4, &[vec![1.0]], 8);
    eprintln!(
        "opaque block: max change {:.4} (beyond 1 − T: {:.4}); culled: POF {}, feedback {}, exact {}",
        e.worst, e.excess, e.pof, e.feedback, e.exact
    );
    assert!(e.excess <= 2.0 / 255.0);
    // The ratio means something only if the oracle culls: a solid block hides most of
    // its bricks from every view.
    assert!(
        e.exact > 4 * 16,
        "the oracle culled only {} bricks over 4 views",
        e.exact
    );
    assert!(
        e.pof as f64 >= 0.9 * e.exact as f64,
        "POF {} vs exact {}",
        e.pof,
        e.exact
    );
}

#[test]
fn feedback_credits_cull_nothing_a_translucent_medium_still_shows() {
    // A uniform translucent medium in bricks of 8: no brick is opaque (optical depth 0.41
    // along an axis), seen along an axis every brick's POF bound is close to its real depth,
    // and a pixel passes T only some layers deep. So the bricks just in front of that depth
    // are decided on the pending credits (the POF bounds of the bricks decided but not yet
    // cast): a larger credit, or a looser test against it, culls bricks the image still
    // shows. (On CThead the bounds are too loose for the credits to decide much.)
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [64, 64, 64], 8, |_, _, _| 150.0);
    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[100, 0.05], [255, 0.05]]}]}"#).unwrap();
    let pof_path = dir.path().join("medium.pof");
    precompute(&store, &tf, Encoding::Table, &pof_path);
    let r = renderer(&store, &tf, Some(&pof_path), 2);
    let (mut excess, mut pof_culled, mut fb_culled) = (f32::MIN, 0, 0);
    for (theta, phi) in [(180.0, 0.0), (90.0, 0.0), (90.0, 90.0)] {
        let cam = camera(&r, theta, phi, Projection::Ortho, 64, 64);
        for threshold in [0.8, 0.9] {
            for prefetch in [8, 64, 200] {
                let s = |cull| FrameSettings {
                    cull,
                    threshold,
                    prefetch,
                    caster: CasterKind::Simd,
                    ..FrameSettings::plain()
                };
                let (none, _) = r.render(&cam, &[1.0], &s(CullMode::None)).unwrap();
                let (fb, st) = r.render(&cam, &[1.0], &s(CullMode::Feedback)).unwrap();
                excess = excess.max(max_abs(&none, &fb) - (1.0 - threshold as f32));
                pof_culled += st.bricks_culled_pof;
                fb_culled += st.bricks_culled_feedback;
            }
        }
    }
    eprintln!("beyond 1 − T: {excess:.4}; culled: POF {pof_culled}, feedback {fb_culled}");
    assert!(excess <= 2.0 / 255.0, "a pixel moved {excess} beyond 1 − T");
    assert!(
        pof_culled > 0,
        "the POFs culled nothing: the credits would decide nothing"
    );
}

#[test]
fn equation_3_is_linear_in_k_at_the_extremes() {
    let dir = tempfile::tempdir().unwrap();
    let store_path = analytic_store(dir.path(), [40, 40, 40], 16, |x, y, _| 100.0 + 2.0 * x + y);
    let tf = TfFamily::parse(
        r#"{"bases": [{"opacity": [[90, 0.2], [200, 0.2]]}, {"opacity": [[100, 0.999999], [255, 0.999999]]}]}"#,
    )
    .unwrap();
    let pofs = precompute(&store_path, &tf, Encoding::Table, &dir.path().join("x.pof"));
    let store = Store::open(&store_path).unwrap();
    let (mut one, mut scaled) = (Vec::new(), Vec::new());
    let mut near = pof::PofCursor::default();
    let d = DVec3::new(0.3, -0.5, 0.8).normalize();
    let mut nonzero = 0;
    for id in 0..store.grid().len() as u32 {
        for basis in 0..2 {
            let mut k = vec![0.0; 2];
            k[basis] = 1.0;
            pofs.depths(
                id,
                PofWeighting {
                    k: &k,
                    combine: Combine::Bound,
                },
                d,
                &mut near,
                &mut one,
            )
            .unwrap();
            for factor in [1e-4, 1e4, 1e30] {
                k[basis] = factor;
                pofs.depths(
                    id,
                    PofWeighting {
                        k: &k,
                        combine: Combine::Bound,
                    },
                    d,
                    &mut near,
                    &mut scaled,
                )
                .unwrap();
                for (a, b) in one.iter().zip(&scaled) {
                    assert!(b.is_finite(), "k = {factor}: depth {b}");
                    assert!(
                        (b - a * factor).abs() <= 1e-12 * b.abs().max(1e-300),
                        "{b} vs {a}·{factor}"
                    );
                    nonzero += (*a > 0.0) as usize;
                }
            }
        }
    }
    assert!(nonzero > 0);
}

#[test]
fn culled_bricks_are_never_read_and_new_weights_touch_no_stored_file() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [64, 64, 64], 16, |x, y, z| {
        150.0 + 40.0 * ((x * 0.2).sin() * (y * 0.3).cos() * (z * 0.1).sin())
    });
    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[100, 0.3], [255, 0.3]]}, {"opacity": [[0, 0.0], [120, 0.01], [255, 0.0]]}]}"#).unwrap();
    let pof_path = dir.path().join("b.pof");
    precompute(&store, &tf, Encoding::Table, &pof_path);
    let before = (
        std::fs::read(&store).unwrap(),
        std::fs::read(&pof_path).unwrap(),
    );
    let s = Store::open(&store).unwrap();
    let mut rng = Rng(4);
    for _ in 0..3 {
        // A fresh renderer each time: cold caches, so every visible brick is read once.
        let r = renderer(&store, &tf, Some(&pof_path), 2);
        let k = vec![0.1 + 5.0 * rng.f64(), 10.0 * rng.f64()];
        let (t, p) = rng.view();
        let cam = camera(&r, t, p, Projection::Ortho, 96, 96);
        let settings = FrameSettings {
            cull: CullMode::Pof,
            ..FrameSettings::plain()
        };
        let (_, st) = r.render(&cam, &k, &settings).unwrap();
        assert!(st.bricks_culled > 0, "the opaque block must cull");
        let visible_bytes: u64 = st
            .visible_ids
            .iter()
            .map(|&id| s.entry(id).unwrap().len as u64)
            .sum();
        assert_eq!(
            st.bytes_read, visible_bytes,
            "bytes read must be exactly the visible bricks'"
        );
    }
    let after = (
        std::fs::read(&store).unwrap(),
        std::fs::read(&pof_path).unwrap(),
    );
    assert!(
        before == after,
        "rendering with new weights changed a stored file"
    );
}

/// Culling with each level's POFs (bricks drawn at levels 1 and 2, and perspective cuts that
/// mix levels) changes no pixel by more than 1 − T, and culls: the conservativeness of
/// `pof_culling_matches_the_oracle_on_an_opaque_block` at levels > 0.
#[test]
fn pof_culling_stays_within_the_threshold_at_every_level() {
    let dir = tempfile::tempdir().unwrap();
    let store_path = analytic_store(dir.path(), [64, 64, 64], 8, |x, y, z| {
        150.0 + 40.0 * ((x * 0.2).sin() * (y * 0.3).cos() * (z * 0.1).sin())
    });
    let tf = TfFamily::parse(r#"{"bases": [{"opacity": [[100, 0.12], [255, 0.12]]}]}"#).unwrap();
    let store = Arc::new(Store::open(&store_path).unwrap());
    assert!(store.levels() >= 3);
    let opts = PofOptions {
        views: ViewGrid {
            n_theta: 24,
            n_phi: 24,
        },
        encoding: Encoding::Table,
        sets: false,
        subdiv: 2,
    };
    let base = dir.path().join("b.pof");
    let coarse = level_pofs(&store, &tf, opts, &base, 1..store.levels());
    let r = Renderer::new(store.clone(), &tf, None, 64 << 20, 2, Curve::Hilbert)
        .with_level_pofs(coarse);
    let mut rng = Rng(5);
    let (mut worst, mut culled) = (0f32, [0usize; 3]);
    for v in 0..4 {
        let (t, p) = rng.view();
        let proj = if v % 2 == 0 {
            Projection::Ortho
        } else {
            Projection::Perspective { fov: 50.0 }
        };
        let cam = camera(&r, t, p, proj, 96, 96);
        for (i, lod) in [Lod::Level(1), Lod::Level(2), Lod::Auto { pixels: 0.5 }]
            .into_iter()
            .enumerate()
        {
            let s = |cull| FrameSettings {
                cull,
                lod,
                ..FrameSettings::plain()
            };
            let (none, _) = r.render(&cam, &[1.0], &s(CullMode::None)).unwrap();
            let (img, st) = r.render(&cam, &[1.0], &s(CullMode::Pof)).unwrap();
            worst = worst.max(max_abs(&none, &img));
            culled[i] += st.bricks_culled;
        }
    }
    eprintln!("levels: max change {worst:.4}; culled {culled:?}");
    assert!(
        worst <= 0.05 + 2.0 / 255.0,
        "culling changed a pixel by {worst}"
    );
    assert!(
        culled[0] > 0 && culled[1] > 0,
        "level POFs culled nothing: {culled:?}"
    );
}
