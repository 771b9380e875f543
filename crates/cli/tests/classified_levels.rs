//! Classified coarse levels: each coarse voxel holds, per basis, the means of σᵢ, σᵢcᵢ and
//! σᵢ∇v over its level-0 footprint, so any weighting is exact without recomputing; the casters
//! draw them alike at every width and thread count; culling stays conservative; a store
//! without a current file renders its value pyramid with one warning.

// The oracle indexes bases, weights and channels by the same index.
#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use pofvol::camera::Projection;
use pofvol::classes::{self, ClassLevels, SUBSAMPLES};
use pofvol::lod::Lod;
use pofvol::pof::{self, Encoding, PofOptions, ViewGrid};
use pofvol::render::{CasterKind, CullMode, FrameSettings, Renderer};
use pofvol::scene::RenderSettings;
use pofvol::tf::{BasisTables, TableAxis, TfFamily};
use pofvol_bricks::{Curve, Store};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const DIMS: [u64; 3] = [40, 36, 44];

/// The store of `f` over `dims` (brick `brick`, levels auto, at least `levels` of them),
/// the TF `tf_json` and its classified levels beside it: (store, TF file, TF, classes file).
fn classified_scene(
    dir: &Path,
    dims: [u64; 3],
    brick: u32,
    f: impl Fn(f64, f64, f64) -> f64,
    tf_json: &str,
    levels: usize,
) -> (PathBuf, PathBuf, TfFamily, PathBuf) {
    let store = analytic_store(dir, dims, brick, f);
    let tf_path = dir.join("tf.json");
    std::fs::write(&tf_path, tf_json).unwrap();
    let tf = TfFamily::load(&tf_path).unwrap();
    let classes = pof::classes_path(&pof::family_path(&store, &tf));
    let s = Store::open(&store).unwrap();
    assert!(s.levels() >= levels, "levels: {}", s.levels());
    with_threads(2, || classes::compute(&s, &tf, &classes, &|_, _| {})).unwrap();
    (store, tf_path, tf, classes)
}

/// The blob store (brick 8), its TF and its classified levels beside it.
fn blob_scene(dir: &Path) -> (PathBuf, PathBuf, TfFamily, PathBuf) {
    classified_scene(dir, DIMS, 8, blobs, BLOB_TF, 3)
}

fn classified_renderer(store: &Path, tf: &TfFamily, classes: &Path, threads: usize) -> Renderer {
    let s = Store::open(store).unwrap();
    let c = ClassLevels::open(classes, &s, tf).unwrap();
    Renderer::new(Arc::new(s), tf, None, 256 << 20, threads, Curve::Hilbert).with_classes(Some(c))
}

fn at_level(level: usize, caster: CasterKind) -> FrameSettings {
    FrameSettings {
        lod: Lod::Level(level),
        caster,
        ..FrameSettings::plain()
    }
}

const SUB3: usize = SUBSAMPLES * SUBSAMPLES * SUBSAMPLES;

/// The trilinear interpolant of the blob volume's u8 voxels (edges repeated) at sub-point
/// `sub` of voxel `i`'s cell (offset −½ + (j + ½)/S per axis, X fastest), and the
/// interpolant's gradient there (voxel units).
fn interpolated_with_gradient(i: [u64; 3], sub: usize) -> (f32, [f64; 3]) {
    let s = SUBSAMPLES;
    let j = [sub % s, (sub / s) % s, sub / (s * s)];
    let p: [f64; 3] = [0, 1, 2].map(|a| i[a] as f64 - 0.5 + (j[a] as f64 + 0.5) / s as f64);
    let voxel = |c: [i64; 3]| {
        let c = [0, 1, 2].map(|a| c[a].clamp(0, DIMS[a] as i64 - 1) as f64);
        blobs(c[0], c[1], c[2]).clamp(0.0, 255.0) as u8 as f64
    };
    let lo = p.map(|v| v.floor());
    let mut v = 0.0;
    let mut g = [0f64; 3];
    for q in 0..8 {
        let b = [q & 1, (q >> 1) & 1, (q >> 2) & 1];
        let along = |a: usize| {
            if b[a] == 1 {
                p[a] - lo[a]
            } else {
                1.0 - (p[a] - lo[a])
            }
        };
        let c = voxel([0, 1, 2].map(|a| lo[a] as i64 + b[a] as i64));
        v += (0..3).map(along).product::<f64>() * c;
        for d in 0..3 {
            let sign = if b[d] == 1 { 1.0 } else { -1.0 };
            g[d] += sign * (0..3).filter(|&a| a != d).map(along).product::<f64>() * c;
        }
    }
    (v as f32, g)
}

/// The weighted family's own footprint statistics, from the level-0 values (classified at
/// `SUBSAMPLES`³ points of each voxel's cell, as the casters classify the interpolant): at extreme
/// weights (one basis 10⁶ times the other, one basis off) the file computed once with the
/// file's weights gives Σ kᵢσ̄ᵢ and Σ kᵢ(σᵢcᵢ)‾ equal to the means of Σ kᵢσᵢ(v) and
/// Σ kᵢσᵢ(v)cᵢ(v) over every checked coarse voxel's level-0 voxels (to 10⁻⁴ of the brick's
/// largest weighted σ̄: the records' 16-bit quantization is at most 2/131070 of it), the
/// extinction drawn over a path equal to the gamma-moment formula on that footprint's own
/// mean and variance, and the shading normal Σ kᵢ(σᵢ∇v)‾ equal to the mean of Σ kᵢσᵢ(v)∇v
/// (∇v the interpolant's gradient; to half a step of the normals' 8-bit quantization).
#[test]
fn reweighting_is_exact_without_recompute() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _, tf, classes) = blob_scene(dir.path());
    for k in [
        [1e3f64, 1e-3],
        [1e-3, 50.0],
        [0.0, 1.0],
        [2.0, 0.0],
        [1.0, 1.0],
        [3.0, 0.5],
    ] {
        let (checked, corrected) = check_footprints(&store, &tf, &classes, k, 1..3, false);
        assert!(checked > 100, "only {checked} voxels checked");
        eprintln!("k {k:?}: largest correction {corrected} of the brick's largest");
    }
}

/// Bricks of an odd edge (5): a level-1 voxel's footprint straddles two level-0 bricks on
/// every axis, so its sums come from two brick rows of the streamed pass; every stored voxel
/// of every level still holds its own footprint's statistics.
#[test]
fn footprints_across_odd_bricks_are_summed_once() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _, tf, classes) = classified_scene(dir.path(), DIMS, 5, blobs, BLOB_TF, 4);
    let (checked, _) = check_footprints(&store, &tf, &classes, [3.0, 0.5], 1..4, true);
    assert!(checked > 100, "only {checked} voxels checked");
}

/// Checks, under weights `k`, every own voxel (and with `aprons` every stored voxel: inside
/// the level an apron holds the neighbour's statistics, beyond it the edge voxel's) of every brick of `levels`
/// of the classified file against the footprint statistics computed here from the level-0
/// values; returns the voxels checked and the largest variance correction seen.
fn check_footprints(
    store: &Path,
    tf: &TfFamily,
    classes: &Path,
    k: [f64; 2],
    levels: std::ops::Range<usize>,
    aprons: bool,
) -> (usize, f64) {
    let s = Store::open(store).unwrap();
    let c = ClassLevels::open(classes, &s, tf).unwrap();
    let tables = BasisTables::new(tf, TableAxis::for_store(s.header()));
    let length = 30.0f32;
    let kf = k.map(|x| x as f32);
    let mut checked = 0;
    let mut corrected = 0f64;
    for level in levels {
        let grid = *s.level_grid(level);
        let p = grid.padded() as u64;
        let pv = (p * p * p) as usize;
        let f = 1u64 << level;
        for id in 0..grid.len() as u32 {
            let Some(stored) = c.channels(level, id, false) else {
                continue;
            };
            let stored_normals = c.channels(level, id, true).unwrap();
            let normals = classes::frame_normals(&stored_normals, c.voxels(level), &kf);
            let means = classes::frame_channels(&stored, c.voxels(level), &kf, 0.0);
            let drawn = classes::frame_channels(&stored, c.voxels(level), &kf, length);
            let o = grid.origin(grid.coords(id));
            let a = grid.apron as i64;
            // Every stored voxel of the brick: (voxel, [μ, C], m2).
            let mut wants = Vec::new();
            for lz in 0..p {
                for ly in 0..p {
                    for lx in 0..p {
                        let l = [lx, ly, lz];
                        let own = (0..3).all(|ax| {
                            l[ax] as i64 >= a
                                && l[ax] < p - a as u64
                                && o[ax] + l[ax] - (a as u64) < grid.dims[ax]
                        });
                        if !(own || aprons) {
                            continue;
                        }
                        let g: [u64; 3] = [0, 1, 2].map(|ax| {
                            (o[ax] as i64 + l[ax] as i64 - a).clamp(0, grid.dims[ax] as i64 - 1)
                                as u64
                        });
                        let mut want = [0f64; 8];
                        let mut n = 0.0;
                        for z in g[2] * f..((g[2] + 1) * f).min(DIMS[2]) {
                            for y in g[1] * f..((g[1] + 1) * f).min(DIMS[1]) {
                                for x in g[0] * f..((g[0] + 1) * f).min(DIMS[0]) {
                                    for sub in 0..SUB3 {
                                        let (v, grad) = interpolated_with_gradient([x, y, z], sub);
                                        let e = (tables.axis.coord(v) + 0.5) as usize;
                                        let mut total = 0.0;
                                        for i in 0..2 {
                                            let sig = k[i] * tables.sigma[i][e] as f64;
                                            total += sig;
                                            want[0] += sig;
                                            for q in 0..3 {
                                                want[q + 1] += sig * tables.color[i][e][q] as f64;
                                            }
                                        }
                                        want[4] += total * total;
                                        for a in 0..3 {
                                            want[5 + a] += total * grad[a];
                                        }
                                        n += 1.0;
                                    }
                                }
                            }
                        }
                        let v = ((lz * p + ly) * p + lx) as usize;
                        wants.push((v, want.map(|w| w / n)));
                    }
                }
            }
            // The quantization's scale: the brick's largest weighted σ̄, aprons included
            // (each basis' channels are quantized to 1/65535 of their own largest).
            let top = means[..pv].iter().fold(0f32, |m, &v| m.max(v)) as f64;
            // The normals' scale: per basis its largest stored component (each channel is
            // quantized to 1/127 of its own largest magnitude, so half a step per basis).
            let normal_tol: f64 = (0..2)
                .map(|i| {
                    let ch = &stored_normals[3 * i * pv..3 * (i + 1) * pv];
                    k[i] * ch.iter().fold(0f32, |m, &x| m.max(x.abs())) as f64 / 254.0
                })
                .sum::<f64>()
                * 1.01
                + 1e-6;
            for (v, w) in wants {
                for a in 0..3 {
                    let got = normals[v][a] as f64;
                    assert!(
                        (got - w[5 + a]).abs() <= normal_tol,
                        "k {k:?}, level {level}, brick {id}, voxel {v}, normal {a}: {got} against {} (tolerance {normal_tol})",
                        w[5 + a]
                    );
                }
                for q in 0..4 {
                    let got = means[q * pv + v] as f64;
                    assert!(
                        (got - w[q]).abs() <= 1e-4 * top + 1e-7,
                        "k {k:?}, level {level}, brick {id}, voxel {v}, channel {q}: {got} against {} (top {top}, mean {} against {})", means[v], w[0],
                        w[q]
                    );
                }
                let mu = w[0];
                let r = length as f64 * (w[4] - mu * mu).max(0.0) / mu.max(1e-30);
                let expect = if r > 0.0 { mu * r.ln_1p() / r } else { mu };
                let got = drawn[v] as f64;
                assert!(
                    (got - expect).abs() <= 2e-3 * top + 1e-7,
                    "k {k:?}, level {level}, brick {id}, voxel {v}: drawn {got} against {expect} (mean {mu})"
                );
                assert!(got <= means[v] as f64, "drawn above its own mean");
                // The correction and its cross terms are exercised, not only the means.
                corrected = corrected.max((mu - expect) / top);
                checked += 1;
            }
        }
    }
    (checked, corrected)
}

/// Coarse bricks drawn through the classified levels: the same bits from the scalar caster
/// and every SIMD width, with 1 and 3 threads, shaded or not, at levels 1 and 2 and the auto
/// cut; and not the value pyramid's image (the classified path is what draws them).
#[test]
fn classified_frames_are_the_same_bits_everywhere() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _, tf, classes) = blob_scene(dir.path());
    let one = classified_renderer(&store, &tf, &classes, 1);
    let three = classified_renderer(&store, &tf, &classes, 3);
    let values = renderer(&store, &tf, None, 1);
    let k = [1.0, 1.0];
    for (theta, phi, proj) in [
        (60.0, 30.0, Projection::Ortho),
        (100.0, 200.0, Projection::Perspective { fov: 35.0 }),
    ] {
        for lod in [Lod::Level(1), Lod::Level(2), Lod::AUTO] {
            for shade in [false, true] {
                let what = format!("({theta}, {phi}) {proj:?} {lod:?} shade {shade}");
                let cam = camera(&one, theta, phi, proj, 48, 40);
                let s = |caster| FrameSettings {
                    shade,
                    ..at_level(0, caster)
                };
                let s = |caster| FrameSettings { lod, ..s(caster) };
                let (scalar, _) = assert_widths_match_scalar(&what, |caster| {
                    let (img, st) = with_threads(1, || one.render(&cam, &k, &s(caster))).unwrap();
                    (img, st.samples)
                });
                let threaded = with_threads(3, || three.render(&cam, &k, &s(CasterKind::Simd)))
                    .unwrap()
                    .0;
                assert!(same_bits(&threaded, &scalar), "{what}: 3 threads differ");
                if lod != Lod::AUTO {
                    let v = render(&values, &cam, &k, &s(CasterKind::Simd));
                    assert!(
                        max_abs(&v, &scalar) > 1e-3,
                        "{what}: the value pyramid's image"
                    );
                }
            }
        }
    }
}

/// POF and feedback culling with classified coarse bricks keep every pixel within the
/// threshold's 1 − T of the frame without culling (a classified brick's level POFs, which
/// bound the value pyramid, are not credited to it).
#[test]
fn culling_stays_conservative_at_classified_levels() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _, tf, classes) = blob_scene(dir.path());
    let s = Store::open(&store).unwrap();
    let opts = PofOptions {
        views: ViewGrid::parse("8x8").unwrap(),
        encoding: Encoding::Table,
        sets: false,
        subdiv: 2,
    };
    let base = dir.path().join("v.pof");
    let mut pofs = level_pofs(&s, &tf, opts, &base, 0..s.levels());
    let level0 = pofs.remove(0);
    let c = ClassLevels::open(&classes, &s, &tf).unwrap();
    let r = Renderer::new(Arc::new(s), &tf, level0, 256 << 20, 2, Curve::Hilbert)
        .with_level_pofs(pofs)
        .with_classes(Some(c));
    // Heavy weights make the coarse bricks opaque enough that culling happens.
    let k = [30.0, 30.0];
    for (theta, phi) in [(60.0, 30.0), (90.0, -90.0), (150.0, 80.0)] {
        let cam = camera(&r, theta, phi, Projection::Ortho, 48, 40);
        for level in [1, 2] {
            let none = r
                .render(&cam, &k, &at_level(level, CasterKind::Simd))
                .unwrap()
                .0;
            for cull in [CullMode::Pof, CullMode::Feedback] {
                let s = FrameSettings {
                    cull,
                    ..at_level(level, CasterKind::Simd)
                };
                let (img, st) = r.render(&cam, &k, &s).unwrap();
                let d = max_abs(&img, &none);
                assert!(
                    d <= (1.0 - s.threshold as f32) + 1e-4,
                    "({theta}, {phi}) level {level} {cull:?}: off by {d}, {} culled",
                    st.bricks_culled
                );
            }
        }
    }
}

/// A store whose classified levels are stale (another family's, damaged) or missing beside
/// its POFs renders its value pyramid (the image of `classified_levels: false`, bit for bit)
/// with one warning naming the POF precompute (`pofvol pof` in the binary's words); a current
/// file gives no such warning and another image.
#[test]
fn missing_or_stale_classes_warn_and_draw_the_value_pyramid() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf_path, _, classes) = blob_scene(dir.path());
    let settings = |classified| RenderSettings {
        lod: Lod::Level(1),
        size: (40, 40),
        threads: 1,
        classified_levels: classified,
        ..RenderSettings::new(&store, &tf_path)
    };
    let frame = |scene: &pofvol::scene::Scene| {
        scene
            .renderer
            .render(&scene.camera, &scene.k, &scene.settings)
            .unwrap()
            .0
    };
    let values = frame(&settings(false).open().unwrap());
    let current = settings(true).open().unwrap();
    assert!(
        !current
            .warnings
            .iter()
            .any(|w| w.to_string().contains("classified")),
        "{:?}",
        current.warnings
    );
    assert!(max_abs(&frame(&current), &values) > 1e-3);
    let warned = |scene: &pofvol::scene::Scene, what: &str| {
        let w: Vec<String> = scene
            .warnings
            .iter()
            .map(ToString::to_string)
            .filter(|w| w.contains("the POF precompute of"))
            .collect();
        assert_eq!(w.len(), 1, "{what}: {:?}", scene.warnings);
        assert!(
            same_bits(&frame(scene), &values),
            "{what}: not the value pyramid"
        );
    };
    // Another family's file in its place: stale.
    let other = dir.path().join("other.json");
    std::fs::write(&other, BLOB_TF.replace("0.08", "0.09")).unwrap();
    let other_tf = TfFamily::load(&other).unwrap();
    let s = Store::open(&store).unwrap();
    with_threads(2, || classes::compute(&s, &other_tf, &classes, &|_, _| {})).unwrap();
    warned(&settings(true).open().unwrap(), "another family's file");
    // Damaged: a flipped byte in the index.
    let mut bytes = std::fs::read(&classes).unwrap();
    let n = bytes.len();
    bytes[n - 40] ^= 1;
    std::fs::write(&classes, &bytes).unwrap();
    warned(&settings(true).open().unwrap(), "a damaged file");
    // Missing beside the family's POFs (a store whose POFs came before the classified levels).
    std::fs::remove_file(&classes).unwrap();
    let opts = PofOptions {
        views: ViewGrid::parse("4x4").unwrap(),
        encoding: Encoding::Table,
        sets: false,
        subdiv: 1,
    };
    let s = Store::open(&store).unwrap();
    let tf = TfFamily::load(&tf_path).unwrap();
    let family = pof::family_path(&store, &tf);
    with_threads(2, || pof::precompute(&s, &tf, opts, &family, &|_, _| {})).unwrap();
    warned(&settings(true).open().unwrap(), "no file beside the POFs");
}

/// Coarse steps keep the optical depth: in a uniform medium (every footprint's σ its own
/// value, no variance) a classified level l takes one sample per 2ˡ steps over the length
/// of the steps it stands for, so levels 1 and 2, and a perspective frame mixing levels
/// brick by brick (seams between levels on every ray), draw level 0's image: a crack or a
/// double sample at a seam, or a segment composited over the wrong length, would show as a
/// brighter or darker band.
#[test]
fn coarse_steps_keep_the_optical_depth_across_levels() {
    let dir = tempfile::tempdir().unwrap();
    // 130: both bases see it, at an opacity that leaves most rays unsaturated.
    let store = analytic_store(dir.path(), DIMS, 8, |_, _, _| 130.0);
    let tf_path = dir.path().join("blob.json");
    std::fs::write(&tf_path, BLOB_TF).unwrap();
    let tf = TfFamily::load(&tf_path).unwrap();
    let classes = pof::classes_path(&pof::family_path(&store, &tf));
    let s = Store::open(&store).unwrap();
    with_threads(2, || classes::compute(&s, &tf, &classes, &|_, _| {})).unwrap();
    let r = classified_renderer(&store, &tf, &classes, 2);
    let k = [1.0, 1.0];
    for (theta, phi, proj, lods) in [
        (
            60.0,
            30.0,
            Projection::Ortho,
            vec![Lod::Level(1), Lod::Level(2)],
        ),
        (
            100.0,
            200.0,
            Projection::Perspective { fov: 60.0 },
            vec![Lod::Auto { pixels: 2.0 }],
        ),
    ] {
        let cam = camera(&r, theta, phi, proj, 48, 40);
        let fine = render(&r, &cam, &k, &at_level(0, CasterKind::Simd));
        let (_, t) = fine
            .pixels
            .iter()
            .fold((0f32, 1f32), |(a, b), p| (a.max(p[3]), b.min(1.0 - p[3])));
        assert!(
            t < 0.9 && t > 0.01,
            "the medium's opacity: min transmittance {t}"
        );
        for lod in lods {
            let s = FrameSettings {
                lod,
                ..at_level(0, CasterKind::Simd)
            };
            let (img, st) = r.render(&cam, &k, &s).unwrap();
            assert!(
                st.bricks_classified > 0,
                "{lod:?}: nothing drawn classified"
            );
            if matches!(lod, Lod::Auto { .. }) {
                let levels = st.level_bricks.iter().filter(|&&n| n > 0).count();
                assert!(
                    levels >= 2,
                    "{lod:?}: one level only ({:?})",
                    st.level_bricks
                );
            }
            let d = max_abs(&img, &fine);
            assert!(d < 2e-3, "{proj:?} {lod:?}: {d} from level 0's image");
        }
    }
}

/// A sphere whose value ramps from 255 inside to 0 outside over 6 voxels, under one band
/// (a shell about 3 voxels thick): at a coarse level the shell crosses the coarse voxels,
/// and lit by the gradient of the coarse σ it shows terraces (wood-grain rings).
const SHELL_TF: &str = r#"{ "bases": [
  { "name": "shell", "opacity": [[40, 0.0], [128, 0.5], [216, 0.0]], "color": [[40, 1.0, 0.9, 0.8], [216, 1.0, 0.9, 0.8]] } ],
  "weights": [1.0] }"#;

fn shell(x: f64, y: f64, z: f64) -> f64 {
    let r = ((x - 31.5).powi(2) + (y - 31.5).powi(2) + (z - 31.5).powi(2)).sqrt();
    (255.0 * ((26.0 - r) / 6.0 + 0.5)).clamp(0.0, 255.0)
}

/// Shaded coarse levels are lit by the footprint's mean of the fine gradients: on the shell
/// sphere, against the 4×4-supersampled level 0 (shaded, and not), a shaded coarse level is
/// no further from its reference than the unshaded one from its own, less 0.5 dB. Measured
/// (48², (70°, 120°)): level 1 26.7 dB shaded against 26.2 unshaded, level 2 17.0 against
/// 16.2; lit by the coarse σ's gradient, level 1 was 22.4 dB shaded.
#[test]
fn shaded_coarse_levels_keep_the_surface_orientation() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _, tf, classes) = classified_scene(dir.path(), [64; 3], 8, shell, SHELL_TF, 3);
    let r = classified_renderer(&store, &tf, &classes, 2);
    let (n, ss) = (48, 4);
    let cam = camera(&r, 70.0, 120.0, Projection::Ortho, n, n);
    let big = camera(&r, 70.0, 120.0, Projection::Ortho, n * ss, n * ss);
    // dB of `level` against the supersampled level 0, shaded or not.
    let db = |level: usize, shade: bool| {
        let at = |l: usize| FrameSettings {
            shade,
            ..at_level(l, CasterKind::Simd)
        };
        let reference = pofvol::supersample::box_filter(&render(&r, &big, &[1.0], &at(0)), ss);
        let img = render(&r, &cam, &[1.0], &at(level));
        pofvol::image::compare(&img, &reference).unwrap().psnr
    };
    for level in [1, 2] {
        let (lit, plain) = (db(level, true), db(level, false));
        eprintln!("level {level}: {lit:.2} dB shaded, {plain:.2} dB unshaded");
        assert!(
            lit >= plain - 0.5,
            "level {level}: shading costs {:.2} dB (shaded {lit:.2}, unshaded {plain:.2})",
            plain - lit
        );
    }
}
