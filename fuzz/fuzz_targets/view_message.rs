//! Fuzzes the viewer's message parser (`pofvol view`, client to server): arbitrary bytes as
//! one WebSocket message, for TF families of 0 to 8 bases (the first byte chooses).
//!
//! `parse` must answer every input with a request or an error line, never a panic; an
//! accepted request must hold only checked values (finite, in range, one weight a basis).
//! The parser lives in the binary; it is included here by path (it needs only serde).

#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../crates/cli/src/commands/view/message.rs"]
#[allow(dead_code)]
mod message;

fuzz_target!(|data: &[u8]| {
    let Some((&first, rest)) = data.split_first() else {
        return;
    };
    let bases = (first % 9) as usize;
    match message::parse(rest, bases) {
        Ok(r) => {
            let s = &r.state;
            assert!(s.theta.is_finite() && s.phi.is_finite());
            assert!(s.up.iter().all(|u| u.is_finite()));
            assert!(s.zoom > 0.0 && s.zoom <= 1e6);
            assert!(s.threshold > 0.0 && s.threshold < 1.0);
            assert!(s.step > 0.0 && s.step <= 1e4);
            assert_eq!(s.k.len(), bases);
            assert!(s.k.iter().all(|k| (0.0..=1e6).contains(k)));
            if let Some(c) = s.clip {
                assert!(c[0] < c[1] && c[2] < c[3] && c[4] < c[5]);
            }
        }
        Err(e) => assert!(!e.is_empty() && !e.contains('\n')),
    }
});
