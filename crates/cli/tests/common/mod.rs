//! Helpers shared by the integration tests: analytic volumes, stores, renderers.
#![allow(dead_code)]

use pofvol::camera::{Camera, Projection};
use pofvol::pof::{self, PofOptions, PofStore};
use pofvol::render::{FrameSettings, Renderer};
use pofvol::tf::TfFamily;
use pofvol_bricks::{open_source, ConvertOptions, Curve, SourceOverrides, Store};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The repository's root (this package is `crates/cli`): `tf/`, and `../shared/` beside it.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shared data folder, if present. Under CI (`CI=true`) it must be: a missing folder
/// fails the test instead of letting it pass without checking anything.
pub fn data_dir() -> Option<PathBuf> {
    let d = repo_root().join("../shared/data");
    require_under_ci(d.is_dir().then_some(d), "../shared/data")
}

/// `found`, or — when it is `None` and `CI=true` — a panic naming `what`: tests that need
/// outside data skip only outside CI.
pub fn require_under_ci<T>(found: Option<T>, what: &str) -> Option<T> {
    if found.is_none() && std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{what} is missing and CI=true: this test must not skip under CI");
    }
    if found.is_none() {
        eprintln!("{what} missing; skipping");
    }
    found
}

/// `rel` under `../shared/data`, if present. Missing, it is a skip outside CI and a failure
/// under `CI=true`, so that a CI run without the data cannot pass by testing nothing.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let p = repo_root().join("../shared/data").join(rel);
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var("CI").map_or(true, |v| v != "true"),
        "{} is missing, and CI=true: the test cannot run",
        p.display()
    );
    eprintln!("skipped: {} is missing", p.display());
    None
}

/// A small deterministic RNG (xorshift64*).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A random view (θ, φ) in degrees, uniform on the sphere.
    pub fn view(&mut self) -> (f64, f64) {
        (
            (self.f64() * 2.0 - 1.0).acos().to_degrees(),
            self.f64() * 360.0,
        )
    }
}

/// Writes a u8 raw volume from `f` and converts it into a store with `brick`.
pub fn analytic_store(
    dir: &Path,
    dims: [u64; 3],
    brick: u32,
    f: impl Fn(f64, f64, f64) -> f64,
) -> PathBuf {
    let mut bytes = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                bytes.push(f(x as f64, y as f64, z as f64).clamp(0.0, 255.0) as u8);
            }
        }
    }
    let raw = dir.join(format!("v_{}x{}x{}_uint8.raw", dims[0], dims[1], dims[2]));
    std::fs::write(&raw, &bytes).unwrap();
    let store = dir.join(format!("v{brick}.store"));
    convert(&raw, &store, brick, None);
    store
}

/// Converts `input` into `store`.
pub fn convert(input: &Path, store: &Path, brick: u32, spacing: Option<[f64; 3]>) {
    let over = SourceOverrides {
        spacing,
        ..SourceOverrides::default()
    };
    let mut src = open_source(input, &over).unwrap();
    let opts = ConvertOptions {
        brick,
        ..ConvertOptions::default()
    };
    pofvol_bricks::convert(src.as_mut(), input, store, &opts, &|_, _| {}).unwrap();
}

/// Blobs and shells: smooth, with values across the whole u8 range.
pub fn blobs(x: f64, y: f64, z: f64) -> f64 {
    let r1 = ((x - 15.0).powi(2) + (y - 12.0).powi(2) + (z - 20.0).powi(2)).sqrt();
    let r2 = ((x - 26.0).powi(2) + (y - 18.0).powi(2) + (z - 30.0).powi(2)).sqrt();
    let shell = (-((r1 - 9.0) / 2.5).powi(2)).exp() * 200.0;
    let core = (-(r2 / 6.0).powi(2)).exp() * 250.0;
    (shell + core + 20.0 * ((x * 0.3).sin() * (y * 0.2).cos()).abs()).min(255.0)
}

/// A two-basis TF for the u8 analytic volumes.
pub const BLOB_TF: &str = r#"{ "bases": [
  { "name": "soft", "opacity": [[20, 0.0], [80, 0.08], [140, 0.0]], "color": [[20, 1.0, 0.5, 0.2], [140, 0.9, 0.8, 0.3]] },
  { "name": "hard", "opacity": [[120, 0.0], [200, 0.5], [255, 0.6]], "color": [[120, 0.3, 0.6, 1.0], [255, 1.0, 1.0, 1.0]] } ],
  "weights": [1.0, 1.0] }"#;

/// A renderer of `store` with `tf`, optionally with POFs from `pof`.
pub fn renderer(store: &Path, tf: &TfFamily, pof: Option<&Path>, threads: usize) -> Renderer {
    let store = Arc::new(Store::open(store).unwrap());
    let pofs = pof.map(|p| pofvol::pof::PofStore::open(p, &store, tf).unwrap());
    Renderer::new(store, tf, pofs, 512 << 20, threads, Curve::Hilbert)
}

/// Runs `f` on a pool of `n` threads.
pub fn with_threads<T: Send>(n: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
        .install(f)
}

/// A camera for the renderer's volume.
pub fn camera(r: &Renderer, theta: f64, phi: f64, proj: Projection, w: usize, h: usize) -> Camera {
    Camera::new(theta, phi, proj, r.extent(), w, h).unwrap()
}

/// Renders one frame.
pub fn render(r: &Renderer, cam: &Camera, k: &[f64], s: &FrameSettings) -> pofvol::image::Image {
    r.render(cam, k, s).unwrap().0
}

/// The cthead store (spacing 1 1 2), converted once per test binary into a temp folder.
pub fn cthead(dir: &Path) -> Option<PathBuf> {
    let raw = data_dir()?.join("cthead_256x256x113_uint16.raw");
    let store = dir.join("cthead.store");
    convert(&raw, &store, 16, Some([1.0, 1.0, 2.0]));
    Some(store)
}

/// The CThead TF family (`tf/cthead.json`).
pub fn cthead_tf() -> TfFamily {
    TfFamily::load(&repo_root().join("tf/cthead.json")).expect("the repository's tf/cthead.json")
}

/// The SIMD-against-scalar check, written once: renders with the scalar caster and with
/// every SIMD width this CPU runs (`CasterKind::simd_widths`), and asserts that each width
/// gives the scalar image bit for bit and the same `extra` (a sample count, or `()`).
/// Returns the scalar render. `what` names the case in a failure.
pub fn assert_widths_match_scalar<S: PartialEq + std::fmt::Debug>(
    what: &str,
    render: impl Fn(pofvol::frame::CasterKind) -> (pofvol::image::Image, S),
) -> (pofvol::image::Image, S) {
    use pofvol::frame::CasterKind;
    let (scalar, extra) = render(CasterKind::Scalar);
    let widths = CasterKind::simd_widths();
    if !widths.contains(&CasterKind::Simd16) {
        eprintln!("{what}: this CPU has no AVX-512F, the 16-lane loop is not checked here");
    }
    for simd in widths {
        let (img, e) = render(simd);
        assert_eq!(e, extra, "{what}: {simd:?} against scalar");
        assert!(
            same_bits(&img, &scalar),
            "{what}: {simd:?} differs from scalar by {}",
            max_abs(&img, &scalar)
        );
    }
    (scalar, extra)
}

/// Whether two images are the same, bit for bit.
pub fn same_bits(a: &pofvol::image::Image, b: &pofvol::image::Image) -> bool {
    a.pixels.len() == b.pixels.len()
        && a.pixels
            .iter()
            .zip(&b.pixels)
            .all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits))
}

/// Max abs channel difference of two images (RGB and alpha).
pub fn max_abs(a: &pofvol::image::Image, b: &pofvol::image::Image) -> f32 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| (0..4).map(|c| (p[c] - q[c]).abs()).fold(0.0, f32::max))
        .fold(0.0, f32::max)
}

/// POFs of `store` for `tf` at each level of `levels`, computed beside `base`
/// (`pof::level_path`) on 2 threads and opened.
pub fn level_pofs(
    store: &Store,
    tf: &TfFamily,
    opts: PofOptions,
    base: &Path,
    levels: std::ops::Range<usize>,
) -> Vec<Option<PofStore>> {
    levels
        .map(|l| {
            let p = pof::level_path(base, l);
            with_threads(2, || {
                pof::precompute_level(store, l, tf, opts, &p, &|_, _| {})
            })
            .unwrap();
            Some(PofStore::open_level(&p, store, l, tf).unwrap())
        })
        .collect()
}

pub mod binary;

/// Root-mean-square difference of two images' RGB channels.
pub fn rmse(a: &pofvol::image::Image, b: &pofvol::image::Image) -> f64 {
    let sum: f64 = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| (0..3).map(|c| ((p[c] - q[c]) as f64).powi(2)).sum::<f64>())
        .sum();
    (sum / (3 * a.pixels.len().max(1)) as f64).sqrt()
}
