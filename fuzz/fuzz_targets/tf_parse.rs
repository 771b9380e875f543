//! Fuzzes the transfer-function parser: arbitrary text as a TF file.
//!
//! `TfFamily::parse` must refuse bad input with a message; an accepted family must then be
//! usable: evaluating its bases, parsing `--k` weights, tabulating it and combining the
//! tables must not panic; extinction must be finite and non-negative, and a frame table's
//! transmittance in [0, 1].

#![no_main]

use libfuzzer_sys::fuzz_target;
use pofvol::tf::{BasisTables, TableAxis, TfFamily};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(tf) = TfFamily::parse(text) else {
        return;
    };
    for b in &tf.bases {
        // Data values are finite (stores refuse NaN/inf), so only finite values are asked;
        // `color_at(NaN)` is a known panic, see `crates/cli/tests/hostile.rs`
        // (`basis_color_at_nan_does_not_panic`).
        for v in [-1e30, -1.0, 0.0, 0.5, 1.0, 37.0, 255.0, 4095.0, 1e30] {
            let _ = b.opacity_at(v);
            let s = b.sigma_at(v);
            assert!(s >= 0.0 && s.is_finite(), "sigma({v}) = {s}");
            let _ = b.color_at(v);
        }
        // The points themselves and the midpoints between them are the edge cases.
        for w in b.opacity.windows(2) {
            for v in [w[0].0, 0.5 * w[0].0 + 0.5 * w[1].0, w[1].0] {
                let s = b.sigma_at(v);
                assert!(s >= 0.0 && s.is_finite(), "sigma({v}) = {s}");
                let c = b.color_at(v);
                assert!(c.iter().all(|x| x.is_finite()), "color({v}) = {c:?}");
            }
        }
    }
    let ones = vec!["1"; tf.bases.len()].join(",");
    let k = tf
        .parse_weights(&ones)
        .expect("one weight per basis parses");
    let _ = tf.parse_weights("1,-1");
    let axis = TableAxis {
        lo: 0.0,
        scale: 1.0,
        len: 256,
    };
    let tables = BasisTables::new(&tf, axis);
    // The file's weights (any finite kᵢ ≥ 0, huge ones too) and unit weights; a usual
    // step and a huge one.
    for weights in [&k, &tf.weights] {
        for delta in [0.5, 1e30] {
            let frame = tables.combine(weights, delta);
            for v in [0.0f32, 1.0, 100.0, 255.0, 1e9, -5.0] {
                let x = frame.lookup(v);
                assert!(x.iter().all(|c| c.is_finite()), "lookup({v}) = {x:?}");
                assert!((0.0..=1.0).contains(&x[0]), "transmittance {x:?}");
            }
        }
    }
    let _ = tables.empty(&tf.weights, 0.0, 255.0);
});
