//! Shading gradients that do not terrace on integer data: stores with an apron
//! of 2 shade with central differences interpolated trilinearly; every caster width gives
//! the scalar caster's image bit for bit, and the reference shades with the same filter.

mod common;

use common::{assert_widths_match_scalar, blobs, camera, render, renderer, BLOB_TF};
use pofvol::camera::Projection;
use pofvol::frame::{CasterKind, CullMode, FrameSettings};
use pofvol::image::{compare, Image};
use pofvol::raycast::reference::{render_reference, DenseVolume, REFERENCE_STEP};
use pofvol::tf::TfFamily;
use pofvol::tf::WeightedFamily;
use pofvol_bricks::{open_source, ConvertOptions, SourceOverrides, Store};
use std::path::{Path, PathBuf};

/// A u8 volume of `f`, converted with bricks of 16 and `apron`.
fn store(dir: &Path, dims: [u64; 3], apron: u32, f: impl Fn(f64, f64, f64) -> f64) -> PathBuf {
    let mut bytes = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                bytes.push(f(x as f64, y as f64, z as f64).round().clamp(0.0, 255.0) as u8);
            }
        }
    }
    let raw = dir.join(format!("g_{}x{}x{}_uint8.raw", dims[0], dims[1], dims[2]));
    std::fs::write(&raw, &bytes).unwrap();
    let out = dir.join(format!("g{apron}.store"));
    let mut src = open_source(&raw, &SourceOverrides::default()).unwrap();
    let opts = ConvertOptions {
        brick: 16,
        apron,
        ..ConvertOptions::default()
    };
    pofvol_bricks::convert(src.as_mut(), &raw, &out, &opts, &|_, _| {}).unwrap();
    out
}

fn shaded(caster: CasterKind) -> FrameSettings {
    FrameSettings {
        step: 0.25,
        cull: CullMode::None,
        caster,
        shade: true,
        ..FrameSettings::plain()
    }
}

/// Total variation of the red channel within `radius` pixels of the image centre (inside
/// the surface's silhouette): terraces are rings of sharp steps.
fn roughness(img: &Image, radius: f64) -> f64 {
    let (cx, cy) = (img.width as f64 / 2.0, img.height as f64 / 2.0);
    let mut tv = 0.0;
    for y in 0..img.height - 1 {
        for x in 0..img.width - 1 {
            if ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt() > radius {
                continue;
            }
            let p = img.get(x, y)[0] as f64;
            tv += (img.get(x + 1, y)[0] as f64 - p).abs() + (img.get(x, y + 1)[0] as f64 - p).abs();
        }
    }
    tv
}

#[test]
fn apron_2_shades_with_central_differences_bit_for_bit_in_every_caster() {
    let dir = tempfile::tempdir().unwrap();
    let path = store(dir.path(), [37, 29, 45], 2, blobs);
    let one = store(dir.path(), [37, 29, 45], 1, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let r = renderer(&path, &tf, None, 2);
    let r1 = renderer(&one, &tf, None, 2);
    let vol = DenseVolume::load(
        &Store::open(&path).unwrap(),
        WeightedFamily::new(&tf, &tf.weights),
    )
    .unwrap();
    for proj in [Projection::Ortho, Projection::Perspective { fov: 40.0 }] {
        let cam = camera(&r, 55.0, 130.0, proj, 64, 64);
        let (b, ()) = assert_widths_match_scalar(&format!("{proj:?}"), |c| {
            (render(&r, &cam, &tf.weights, &shaded(c)), ())
        });
        // The filter is in use: the apron-1 store of the same voxels shades otherwise.
        let cell = render(&r1, &cam, &tf.weights, &shaded(CasterKind::Scalar));
        assert!(compare(&b, &cell).unwrap().max_abs > 0.01, "{proj:?}");
        // The reference shades with the same filter.
        let truth = render_reference(
            &vol,
            WeightedFamily::new(&tf, &tf.weights),
            &cam,
            r.spacing(),
            REFERENCE_STEP,
            true,
        );
        let c = compare(&b, &truth).unwrap();
        assert!(c.psnr >= 38.0, "{proj:?}: shaded PSNR {:.1}", c.psnr);
    }
}

#[test]
fn central_differences_do_not_terrace_on_integer_data() {
    let dir = tempfile::tempdir().unwrap();
    // A ball whose values fall off slowly (a ramp 4 values per voxel, rounded to integers):
    // the cell gradient follows the rounding steps; the central one the ball.
    let f = |x: f64, y: f64, z: f64| {
        let r = ((x - 23.5).powi(2) + (y - 23.5).powi(2) + (z - 23.5).powi(2)).sqrt();
        200.0 - 4.0 * r
    };
    let tf = TfFamily::parse(
        r#"{ "bases": [ { "opacity": [[130, 0.0], [140, 0.9], [255, 0.9]],
               "color": [[130, 1.0, 1.0, 1.0], [255, 1.0, 1.0, 1.0]] } ] }"#,
    )
    .unwrap();
    let mut tv = Vec::new();
    for apron in [1, 2] {
        let path = store(dir.path(), [48, 48, 48], apron, f);
        let r = renderer(&path, &tf, None, 2);
        let cam = camera(&r, 70.0, 20.0, Projection::Ortho, 96, 96);
        // The surface (value ~135) is a sphere of radius ~16 voxels, ~19 pixels here.
        tv.push(roughness(
            &render(&r, &cam, &tf.weights, &shaded(CasterKind::Simd)),
            14.0,
        ));
    }
    assert!(
        tv[1] < 0.8 * tv[0],
        "central {:.1} vs cell {:.1}",
        tv[1],
        tv[0]
    );
}
