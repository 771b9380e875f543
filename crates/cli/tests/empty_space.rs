//! Empty-space skipping inside bricks changes no bit: every caster, shaded or not, at either
//! projection and thread count, gives the image it gives without skipping, on real CT and
//! on the phantom; and the samples it skips are exactly the ones it no longer takes.

mod common;

use common::*;
use pofvol::camera::Projection;
use pofvol::render::{CasterKind, CullMode, FrameSettings};
use pofvol::tf::TfFamily;
use std::path::{Path, PathBuf};

/// The synth phantom (u16, skin and bone shells), through the command line.
fn phantom(dir: &Path) -> PathBuf {
    let store = dir.join("phantom.store");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pofvol"))
        .args(["synth", "-o"])
        .arg(&store)
        .args(["--dims", "96", "96", "80"])
        .output()
        .expect("run pofvol synth");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    store
}

fn phantom_tf() -> TfFamily {
    TfFamily::load(&repo_root().join("tf/phantom.json")).unwrap()
}

/// Renders `store` with skipping on and off for every caster, shading, view and thread
/// count, and checks the bits and the counts.
fn skipping_changes_no_bit(store: &Path, tf: &TfFamily, size: usize) {
    let views = [
        (60.0, 30.0, Projection::Ortho),
        (115.0, -70.0, Projection::Perspective { fov: 35.0 }),
    ];
    let casters: Vec<CasterKind> = [CasterKind::Scalar]
        .into_iter()
        .chain(CasterKind::simd_widths())
        .collect();
    let mut skipped_somewhere = false;
    for threads in [1, 2] {
        let r = renderer(store, tf, None, threads);
        with_threads(threads, || {
            for &(t, p, proj) in &views {
                let cam = camera(&r, t, p, proj, size, size);
                for shade in [false, true] {
                    // The scalar caster's counts with skipping, which every caster must give.
                    let mut want = None;
                    for &caster in &casters {
                        let frame = |cell_skipping| FrameSettings {
                            step: 0.5,
                            cull: CullMode::None,
                            caster,
                            shade,
                            cell_skipping,
                            ..FrameSettings::plain()
                        };
                        let (on, son) = r.render(&cam, &tf.weights, &frame(true)).unwrap();
                        let (off, soff) = r.render(&cam, &tf.weights, &frame(false)).unwrap();
                        let what =
                            format!("{threads}t ({t},{p}) {proj:?} shade {shade} {caster:?}");
                        assert!(
                            same_bits(&on, &off),
                            "{what}: skipping changed the image by {}",
                            max_abs(&on, &off)
                        );
                        // Off, nothing is skipped; on, what is skipped is what is not taken.
                        assert_eq!(soff.samples_skipped, 0, "{what}");
                        assert_eq!(son.samples + son.samples_skipped, soff.samples, "{what}");
                        skipped_somewhere |= son.samples_skipped > 0;
                        let counts = (son.samples, son.samples_skipped);
                        assert_eq!(*want.get_or_insert(counts), counts, "{what}: counts");
                    }
                }
            }
        });
    }
    assert!(
        skipped_somewhere,
        "the scenes must have transparent cells to skip"
    );
}

#[test]
fn skipping_transparent_cells_changes_no_bit_on_real_ct() {
    let dir = tempfile::tempdir().unwrap();
    let Some(store) = cthead(dir.path()) else {
        return;
    };
    skipping_changes_no_bit(&store, &cthead_tf(), 96);
}

#[test]
fn skipping_transparent_cells_changes_no_bit_on_the_phantom() {
    let dir = tempfile::tempdir().unwrap();
    skipping_changes_no_bit(&phantom(dir.path()), &phantom_tf(), 96);
}
