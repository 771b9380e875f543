//! The clipping box: it agrees with the clipped f64 reference, reads no brick outside the
//! box, gives the SIMD and scalar casters the same bits, and keeps POF culling conservative.

mod common;

use common::*;
use pofvol::camera::Projection;
use pofvol::clip::ClipBox;
use pofvol::image::{compare, Image};
use pofvol::pof::{self, Encoding, PofOptions, PofStore, ViewGrid};
use pofvol::raycast::reference::{render_reference_clipped, DenseVolume, ReferenceShot};
use pofvol::render::{CasterKind, CullMode, FrameSettings};
use pofvol::tf::{TfFamily, WeightedFamily};
use pofvol_bricks::Store;

fn clip(v: [f64; 6]) -> ClipBox {
    ClipBox::from_bounds(&v).unwrap()
}

fn settings(caster: CasterKind, cull: CullMode, clip: Option<ClipBox>) -> FrameSettings {
    FrameSettings {
        caster,
        cull,
        clip,
        ..FrameSettings::plain()
    }
}

fn max_abs(a: &Image, b: &Image) -> f32 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .flat_map(|(p, q)| (0..3).map(move |c| (p[c] - q[c]).abs()))
        .fold(0.0, f32::max)
}

/// A box that cuts through bricks of 8 on every axis (not on brick faces).
const BOX: [f64; 6] = [5.5, 30.0, 9.0, 27.5, 3.0, 37.0];

#[test]
fn clipped_render_agrees_with_the_clipped_reference() {
    let dir = tempfile::tempdir().unwrap();
    let path = analytic_store(dir.path(), [40, 36, 44], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let k = tf.weights.clone();
    let r = renderer(&path, &tf, None, 2);
    let store = Store::open(&path).unwrap();
    let vol = DenseVolume::load(&store, WeightedFamily::new(&tf, &k)).unwrap();
    let c = clip(BOX);
    for (t, p, proj) in [
        (90.0, -90.0, Projection::Ortho),
        (63.0, 37.0, Projection::Ortho),
        (120.0, 200.0, Projection::Perspective { fov: 35.0 }),
    ] {
        let cam = camera(&r, t, p, proj, 48, 40);
        let (img, _) = with_threads(2, || {
            r.render(
                &cam,
                &k,
                &settings(CasterKind::Simd, CullMode::None, Some(c)),
            )
        })
        .unwrap();
        let shot = ReferenceShot {
            vol: &vol,
            member: WeightedFamily::new(&tf, &k),
            camera: &cam,
            spacing: r.spacing(),
            step: 1.0 / 16.0,
        };
        let reference = |clip| with_threads(2, || render_reference_clipped(&shot, false, clip));
        let want = reference(Some(&c));
        let psnr = compare(&img, &want).unwrap().psnr;
        assert!(psnr >= 40.0, "({t}, {p}, {proj:?}): {psnr:.1} dB");
        // The clip matters: the unclipped truth is far from the clipped image.
        let whole = compare(&img, &reference(None)).unwrap().psnr;
        assert!(
            whole < psnr - 10.0,
            "({t}, {p}): clip changed little ({whole:.1} dB)"
        );
    }
}

#[test]
fn no_brick_outside_the_box_is_read_and_the_counts_add_up() {
    let dir = tempfile::tempdir().unwrap();
    let path = analytic_store(dir.path(), [40, 36, 44], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let k = tf.weights.clone();
    let store = Store::open(&path).unwrap();
    let g = *store.grid();
    let c = clip(BOX);
    let frame = |clip| {
        // A fresh renderer each time: every brick cast is read from the store.
        let r = renderer(&path, &tf, None, 2);
        let cam = camera(&r, 70.0, 20.0, Projection::Ortho, 40, 40);
        with_threads(2, || {
            r.render(&cam, &k, &settings(CasterKind::Simd, CullMode::None, clip))
        })
        .unwrap()
        .1
    };
    let (st, whole) = (frame(Some(c)), frame(None));
    assert!(st.bricks_clipped > 0, "the box leaves bricks outside");
    assert_eq!(whole.bricks_clipped, 0);
    assert_eq!(
        st.bricks_empty
            + st.bricks_clipped
            + st.bricks_offscreen
            + st.bricks_culled
            + st.bricks_visible,
        st.bricks_total
    );
    for &id in &st.visible_ids {
        let ob = g.owned_box(g.coords(id));
        // Owned box [lo, hi) in voxels (spacing 1) overlaps the clip box.
        let overlaps = (0..3).all(|a| ob[a].0 < c.hi[a] && ob[a].1 > c.lo[a]);
        assert!(
            overlaps,
            "brick {id} {ob:?} lies outside the clip box but was read"
        );
    }
    assert!(
        st.bytes_read < whole.bytes_read,
        "{} vs {}",
        st.bytes_read,
        whole.bytes_read
    );
}

#[test]
fn simd_and_scalar_give_the_same_bits_when_clipped() {
    let dir = tempfile::tempdir().unwrap();
    let path = analytic_store(dir.path(), [40, 36, 44], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let k = tf.weights.clone();
    let r = renderer(&path, &tf, None, 2);
    let c = clip(BOX);
    for proj in [Projection::Ortho, Projection::Perspective { fov: 40.0 }] {
        let cam = camera(&r, 75.0, -50.0, proj, 37, 29);
        assert_widths_match_scalar(&format!("{proj:?}"), |caster| {
            let (img, s) = with_threads(2, || {
                r.render(&cam, &k, &settings(caster, CullMode::None, Some(c)))
            })
            .unwrap();
            (img, s.samples)
        });
    }
}

/// The blobs behind a wall filling the front half (8 ≤ y < 12) of a layer of bricks: from
/// −y it hides what lies behind.
fn walled(x: f64, y: f64, z: f64) -> f64 {
    if (8.0..12.0).contains(&y) {
        200.0
    } else {
        blobs(x, y, z)
    }
}

#[test]
fn pof_culling_stays_conservative_inside_a_clip() {
    let dir = tempfile::tempdir().unwrap();
    let path = analytic_store(dir.path(), [40, 36, 44], 8, walled);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    // A dense hard basis: 4 voxels of wall are opaque.
    let k = vec![1.0, 4.0];
    let s = Store::open(&path).unwrap();
    let out = dir.path().join("v.pof");
    let opts = PofOptions {
        views: ViewGrid {
            n_theta: 36,
            n_phi: 36,
        },
        encoding: Encoding::Table,
        sets: false,
        subdiv: 2,
    };
    with_threads(2, || pof::precompute(&s, &tf, opts, &out, &|_, _| {})).unwrap();
    PofStore::open(&out, &s, &tf).unwrap();
    let r = renderer(&path, &tf, Some(&out), 2);
    let threshold = FrameSettings::plain().threshold as f32;
    // Clips at y ≥ 12 leave the wall's bricks only their empty back half: credited their
    // POF (half a brick of wall per unit chord), they would cull what now shows through.
    // Clips across x leave the wall's inner bricks wholly inside, whose POFs do cull.
    let (mut culled, mut excess) = (0, 0f32);
    for (t, p, b) in [
        (90.0, -90.0, [0.0, 39.0, 12.0, 35.0, 0.0, 43.0]),
        (80.0, -100.0, [0.0, 39.0, 12.5, 35.0, 2.0, 43.0]),
        (90.0, -90.0, [5.5, 30.0, 0.0, 35.0, 0.0, 43.0]),
    ] {
        let cam = camera(&r, t, p, Projection::Ortho, 48, 48);
        let c = Some(clip(b));
        let (none, _) = with_threads(2, || {
            r.render(&cam, &k, &settings(CasterKind::Simd, CullMode::None, c))
        })
        .unwrap();
        let (img, st) = with_threads(2, || {
            r.render(&cam, &k, &settings(CasterKind::Simd, CullMode::Pof, c))
        })
        .unwrap();
        culled += st.bricks_culled_pof;
        excess = excess.max(max_abs(&none, &img) - (1.0 - threshold));
    }
    assert!(
        excess <= 1e-4,
        "POF culling changed a pixel by {excess} more than 1 − T"
    );
    assert!(
        culled > 0,
        "POFs cull something inside the clip (else nothing is tested)"
    );
}
