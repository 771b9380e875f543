//! Reading a level into the caches between frames (`Renderer::warming`, `warm_some`, what
//! the viewer does while idle): the level's non-empty bricks are read once, only into free
//! cache room; a frame afterwards reads nothing from the store and is the same bits as the
//! frame of a renderer that never warmed.

mod common;

use common::{analytic_store, blobs, camera, renderer, same_bits, with_threads, BLOB_TF};
use pofvol::camera::Projection;
use pofvol::render::{FrameSettings, Renderer};
use pofvol::tf::TfFamily;
use pofvol_bricks::{Curve, Store};
use std::sync::Arc;

#[test]
fn a_warmed_level_serves_the_next_frame_without_reads_and_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [48, 40, 56], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let k = [1.0, 0.7];
    let s = FrameSettings::plain();
    let cold = renderer(&store, &tf, None, 2);
    let warm = renderer(&store, &tf, None, 2);
    with_threads(2, || {
        let cam = camera(&cold, 70.0, 30.0, Projection::Ortho, 64, 48);
        let (a, sa) = cold.render(&cam, &k, &s).unwrap();
        let mut w = warm.warming(0, &k).unwrap();
        assert!(w.bricks() > 0);
        let mut read = 0;
        while !w.done() {
            read += warm.warm_some(&mut w, 7).unwrap();
        }
        // Every non-empty brick fits the 512 MiB: each read once, and not again.
        assert_eq!(read, w.bricks());
        let mut again = warm.warming(0, &k).unwrap();
        assert_eq!(warm.warm_some(&mut again, usize::MAX).unwrap(), 0);
        let (b, sb) = warm.render(&cam, &k, &s).unwrap();
        assert!(sa.bytes_read > 0, "the cold frame read its bricks");
        assert_eq!(sb.bytes_read, 0, "the warmed frame read from the store");
        assert!(same_bits(&a, &b), "warming changed the image");
    });
}

#[test]
fn warming_fills_only_free_room() {
    let dir = tempfile::tempdir().unwrap();
    let store = analytic_store(dir.path(), [48, 40, 56], 8, blobs);
    let tf = TfFamily::parse(BLOB_TF).unwrap();
    let k = [1.0, 0.7];
    let opened = Arc::new(Store::open(&store).unwrap());
    // Room for a handful of bricks per worker only.
    let budget = 64 << 10;
    let r = Renderer::new(opened, &tf, None, budget, 2, Curve::Hilbert);
    with_threads(2, || {
        let mut w = r.warming(0, &k).unwrap();
        let mut read = 0;
        while !w.done() {
            read += r.warm_some(&mut w, 5).unwrap();
        }
        assert!(read > 0 && read < w.bricks(), "{read} of {}", w.bricks());
        assert!(r.cache_used_bytes() <= budget as u64);
    });
}
