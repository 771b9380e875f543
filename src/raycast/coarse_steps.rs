//! Fewer samples where the level is coarse: a classified brick of level l takes one sample
//! per group of 2ˡ consecutive samples of the contract's global grid p(n) = o + n·s, and
//! composites it over the length of the grid samples it stands for.
//!
//! The seam rule: the groups are global along the ray (group g holds n ∈ [g·2ˡ, (g+1)·2ˡ)),
//! and a brick stands for the grid samples it owns, exactly as at level 0; of each group's
//! samples that a brick owns it takes the first, over the length of all of them. So every
//! grid sample of a ray is stood for exactly once, whatever the levels on either side of a
//! seam (no crack, no double), and a brick composites the optical depth of its own length
//! of ray: Σ weights = its owned samples, as at level 0 (the optical depth is consistent
//! across a level change). A group cut by a seam becomes two shorter segments, one in each
//! brick.

/// The segments (first grid sample, grid samples stood for) of the owned grid samples
/// [n0, n1) of a brick that takes one sample per `stride` (a power of two).
pub(crate) fn segments(n0: u32, n1: u32, stride: u32) -> impl Iterator<Item = (u32, u32)> {
    debug_assert!(stride.is_power_of_two());
    let mut n = n0;
    std::iter::from_fn(move || {
        if n >= n1 {
            return None;
        }
        let end = ((n | (stride - 1)) + 1).min(n1);
        let s = (n, end - n);
        n = end;
        Some(s)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_grid_sample_is_stood_for_once_across_any_seams() {
        // A ray's grid [0, 200) cut into bricks at arbitrary seams, each drawn at its own
        // level: each grid sample lies in exactly one segment, segments start on their
        // level's group or at a seam, and never cross a group boundary.
        let seams = [0u32, 3, 17, 18, 64, 99, 130, 131, 200];
        for levels in [
            [0u32, 1, 2, 3, 2, 1, 0, 4],
            [3; 8],
            [1, 0, 1, 0, 1, 0, 1, 0],
        ] {
            let mut covered = vec![0u32; 200];
            for (w, l) in seams.windows(2).zip(levels) {
                let stride = 1 << l;
                for (n, len) in segments(w[0], w[1], stride) {
                    assert!(len >= 1 && len <= stride);
                    assert!(
                        n % stride == 0 || n == w[0],
                        "segment at {n} of stride {stride}"
                    );
                    assert_eq!(n / stride, (n + len - 1) / stride, "crosses a group");
                    for m in n..n + len {
                        covered[m as usize] += 1;
                    }
                }
            }
            assert!(covered.iter().all(|&c| c == 1), "{covered:?}");
        }
        assert_eq!(segments(5, 5, 4).count(), 0);
        assert_eq!(segments(0, 16, 1).count(), 16);
        assert_eq!(segments(1, 16, 8).collect::<Vec<_>>(), vec![(1, 7), (8, 8)]);
    }
}
