//! Levels of detail: coarse bricks sample their level where its voxels lie, bricks of
//! different levels split every ray's samples without cracks or doubles, and level 0 is the
//! image without levels.

mod common;

use common::*;
use pofvol::camera::Projection;
use pofvol::lod::{cut, cut_kept, drawn_box, sampler_transform, LevelBrick, Lod};
use pofvol::raycast::{Sampler, VoxelData};
use pofvol::render::{CasterKind, CullMode, FrameSettings};
use pofvol::tf::TfFamily;
use pofvol_bricks::Store;

fn settings(caster: CasterKind, lod: Lod) -> FrameSettings {
    FrameSettings {
        cull: CullMode::None,
        caster,
        lod,
        ..FrameSettings::plain()
    }
}

/// A linear ramp's pyramid is the ramp at each coarse voxel's centre (exactly: with
/// gradient (1, 2, 3) every mean is an integer, nothing rounds), so a coarse brick's
/// sampler, read through `sampler_transform` at any level-0 position of its drawn box away
/// from the volume's faces, gives the ramp there. Misplacing level l by its (2ˡ − 1)/2
/// shift is off by 3 at level 1.
#[test]
fn coarse_bricks_sample_their_level_where_its_voxels_lie() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [48u64, 40, 40];
    let ramp = |x: f64, y: f64, z: f64| x + 2.0 * y + 3.0 * z;
    let store = Store::open(&analytic_store(dir.path(), dims, 4, ramp)).unwrap();
    assert!(store.levels() >= 4, "levels: {}", store.levels());
    let mut rng = Rng(7);
    let (mut raw, mut vals) = (Vec::new(), Vec::new());
    for level in 0..3 {
        let grid = *store.level_grid(level);
        let f = (1u64 << level) as f64;
        let tolerance = 1e-3;
        let mut checked = 0;
        for id in 0..grid.len() as u32 {
            let c = grid.coords(id);
            store
                .read_brick_f32(level, id, &mut raw, &mut vals)
                .unwrap();
            let (base, scale) = sampler_transform(&grid, level, c);
            let b = drawn_box(&store, level, c);
            let s = Sampler {
                data: VoxelData::Wide(&vals),
                size: [grid.padded(); 3],
                place: pofvol::sampler::BrickPlacement {
                    base,
                    scale,
                    apron: grid.apron as i32,
                    lo: b.map(|a| a.0 as f32),
                    hi: b.map(|a| a.1 as f32),
                    hi_inclusive: b.map(|a| a.2),
                },
                occupied: &[],
                cells: 1,
            };
            for _ in 0..20 {
                let p = [0, 1, 2].map(|a| b[a].0 + rng.f64() * (b[a].1 - b[a].0));
                // Away from the faces, where levels clamp (and odd edges repeat voxels).
                if (0..3).any(|a| p[a] < 2.0 * f || p[a] > dims[a] as f64 - 1.0 - 3.0 * f) {
                    continue;
                }
                let got = s.sample(p.map(|v| v as f32)) as f64;
                let want = ramp(p[0], p[1], p[2]);
                assert!(
                    (got - want).abs() <= tolerance,
                    "level {level} brick {c:?} at {p:?}: {got} vs {want}"
                );
                checked += 1;
            }
        }
        assert!(checked > 20, "level {level}: {checked} samples checked");
    }
}

/// In a volume of one value every level holds that value and trilinear sampling returns it
/// exactly, so an image depends only on how many samples each ray takes: any level, and any
/// mix of levels, must give level 0's image bit for bit. A sample owned twice (a double) or
/// by no brick (a crack) at a face between bricks of different levels changes it.
#[test]
fn level_seams_neither_crack_nor_double() {
    let dir = tempfile::tempdir().unwrap();
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let path = analytic_store(dir.path(), [37, 29, 45], 8, |_, _, _| 70.0);
    let r = renderer(&path, &tf, None, 2);
    let levels = r.store().levels();
    assert!(levels >= 3, "levels: {levels}");
    let mut mixed = 0;
    for (t, p, proj) in [
        (63.0, 21.0, Projection::Ortho),
        (90.0, 0.0, Projection::Ortho), // along an axis: rays on brick faces
        (140.0, -100.0, Projection::Perspective { fov: 35.0 }),
        (70.0, 200.0, Projection::Perspective { fov: 60.0 }),
    ] {
        let cam = camera(&r, t, p, proj, 64, 48);
        for caster in [CasterKind::Scalar]
            .into_iter()
            .chain(CasterKind::simd_widths())
        {
            let (full, _) = r
                .render(&cam, &tf.weights, &settings(caster, Lod::Level(0)))
                .unwrap();
            let lit = full.pixels.iter().filter(|p| p[3] > 0.2).count();
            assert!(lit > 200, "the scene must show something ({lit} pixels)");
            let mut lods: Vec<Lod> = (1..levels).map(Lod::Level).collect();
            lods.extend([0.3, 1.0, 2.0, 4.0].map(|pixels| Lod::Auto { pixels }));
            for lod in lods {
                let (img, stats) = r.render(&cam, &tf.weights, &settings(caster, lod)).unwrap();
                let drawn = stats.level_bricks.iter().filter(|&&n| n > 0).count();
                mixed += usize::from(drawn > 1);
                let e = max_abs(&img, &full);
                assert!(
                    e == 0.0,
                    "({t},{p}) {proj:?} {caster:?} {lod:?} levels {:?}: max abs {e}",
                    stats.level_bricks
                );
            }
        }
    }
    assert!(mixed >= 4, "perspective cuts must mix levels ({mixed} did)");
}

/// `--lod 0` on a store with levels draws level 0 only, and a level the store lacks is an
/// error naming the flag.
#[test]
fn level_zero_is_full_resolution_and_missing_levels_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let path = analytic_store(dir.path(), [37, 29, 45], 8, blobs);
    let r = renderer(&path, &tf, None, 1);
    let cam = camera(&r, 50.0, 30.0, Projection::Ortho, 32, 32);
    let (_, s) = r
        .render(
            &cam,
            &tf.weights,
            &settings(CasterKind::Simd, Lod::Level(0)),
        )
        .unwrap();
    assert_eq!(s.level, 0);
    assert!(s.level_bricks[0] > 0 && s.level_bricks[1..].iter().all(|&n| n == 0));
    let forced = settings(CasterKind::Simd, Lod::Level(99));
    let Err(e) = r.render(&cam, &tf.weights, &forced) else {
        panic!("level 99 does not exist");
    };
    assert_eq!(
        e.message().setting_at_fault(),
        Some(pofvol::setting::Setting::Lod),
        "{e}"
    );
}

/// `cut_kept` (which drops bricks before sorting a one-level cut) keeps exactly the bricks
/// of `cut` its predicate keeps, in `cut`'s order, and counts all of `cut`: orthographic
/// and forced levels (one level) and perspective auto (an octree cut).
#[test]
fn a_kept_cut_is_the_cut_filtered_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let path = analytic_store(dir.path(), [37, 29, 45], 8, |_, _, _| 70.0);
    let r = renderer(&path, &tf, None, 2);
    let store = r.store();
    let keep = |index: &pofvol_bricks::Level, id: u32| id % 3 != 1 && index.entry(id).max >= 0.0;
    for (t, p, proj, lod) in [
        (63.0, 21.0, Projection::Ortho, Lod::Level(0)),
        (140.0, -100.0, Projection::Ortho, Lod::Level(1)),
        (
            70.0,
            200.0,
            Projection::Perspective { fov: 60.0 },
            Lod::AUTO,
        ),
    ] {
        let cam = camera(&r, t, p, proj, 64, 48);
        let all = cut(store, &cam, r.spacing(), lod).unwrap();
        let (kept, total) = cut_kept(store, &cam, r.spacing(), lod, keep).unwrap();
        let want: Vec<LevelBrick> = all
            .iter()
            .copied()
            .filter(|b| keep(store.level(b.level as usize).unwrap(), b.id))
            .collect();
        assert_eq!(total, all.len(), "({t},{p}) {lod:?}");
        assert!(
            kept.len() < all.len() && !kept.is_empty(),
            "({t},{p}) {lod:?}"
        );
        assert_eq!(kept, want, "({t},{p}) {lod:?}");
    }
}
