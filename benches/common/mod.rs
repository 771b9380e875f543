//! Set-up the benches share: the scene they measure, made once outside the timed loops.
#![allow(dead_code)]

use pofvol::camera::{Camera, Projection};
use pofvol::pof::ViewGrid;
use pofvol::synth::PhantomSource;
use pofvol::tf::TfFamily;
use pofvol_bricks::{convert, open_source, ConvertOptions, Dtype, SourceOverrides, Store};
use std::path::{Path, PathBuf};

/// The shared folder beside the repository (data and peers).
pub fn shared() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared")
}

/// Converts cthead (or a phantom) into `dir` and loads its TF: (label, store, TF).
pub fn scene(dir: &Path) -> (&'static str, Store, TfFamily) {
    let data = shared().join("data/cthead_256x256x113_uint16.raw");
    let tf_path = shared().join("peers/tf/cthead.json");
    let target = dir.join("scene.store");
    let opts = ConvertOptions::default();
    if data.is_file() && tf_path.is_file() {
        let over = SourceOverrides {
            spacing: Some([1.0, 1.0, 2.0]),
            ..SourceOverrides::default()
        };
        let mut src = open_source(&data, &over).expect("open cthead");
        convert(&mut *src, &data, &target, &opts, &|_, _| {}).expect("convert cthead");
        let tf = TfFamily::load(&tf_path).expect("cthead TF");
        ("cthead", Store::open(&target).expect("open store"), tf)
    } else {
        eprintln!(
            "bench: no cthead in {}, using a phantom",
            shared().display()
        );
        let mut src = PhantomSource::new([128; 3], Dtype::U16, 1).expect("phantom");
        convert(&mut src, Path::new("synth"), &target, &opts, &|_, _| {}).expect("convert");
        let tf = TfFamily::parse(pofvol::synth::PHANTOM_TF).expect("phantom TF");
        ("phantom128", Store::open(&target).expect("open store"), tf)
    }
}

/// The POF view grid from environment variable `var` (`TxP`), 12×12 by default.
pub fn views_from_env(var: &str) -> ViewGrid {
    let s = std::env::var(var).unwrap_or_else(|_| "12x12".into());
    ViewGrid::parse(&s).unwrap_or_else(|| panic!("{var}={s} is not TxP"))
}

/// A rayon pool of `threads` threads.
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("rayon pool")
}

/// The benches' camera: front view (θ = 90°, φ = −90°), orthographic, `size`², for a box of
/// `extent`.
pub fn front_camera(extent: glam::DVec3, size: usize) -> Camera {
    Camera::new(90.0, -90.0, Projection::Ortho, extent, size, size).expect("camera")
}
