//! The phase of a pixel's first sample: with jitter, each ray's sample grid starts a
//! fraction u ∈ [0, 1) of a step past P₀, u a hash of the pixel alone. Rays that all start
//! on one plane sample a surface at the same depth offsets, which shows as concentric
//! rings (wood grain) that move with the step; a per-pixel phase breaks them into
//! fine noise. The hash depends on the pixel only (not the frame, the thread or the
//! caster), so a still stays bit-reproducible and every caster gets the same rays.

/// The fraction of a step pixel (i, j)'s first sample lies past P₀, in [0, 1): a
/// multiple of 2⁻²⁴ from an integer hash (Wellons' `lowbias32`) of the pixel.
pub fn first_sample_phase(i: usize, j: usize) -> f64 {
    let mut x = (i as u32).wrapping_mul(0x9e37_79b9) ^ (j as u32).wrapping_mul(0x85eb_ca77);
    for _ in 0..2 {
        x ^= x >> 16;
        x = x.wrapping_mul(0x7feb_352d);
        x ^= x >> 15;
        x = x.wrapping_mul(0x846c_a68b);
        x ^= x >> 16;
    }
    f64::from(x >> 8) / f64::from(1u32 << 24)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Phases lie in [0, 1), spread evenly (each tenth of the range within 10% of its
    /// share over a 256² image), and neighbours are not correlated.
    #[test]
    fn phases_are_uniform_and_uncorrelated() {
        let n = 256;
        let mut bins = [0usize; 10];
        let (mut sum_xy, mut sum_x, mut sum_xx) = (0.0, 0.0, 0.0);
        for j in 0..n {
            for i in 0..n {
                let u = first_sample_phase(i, j);
                assert!((0.0..1.0).contains(&u), "({i}, {j}): {u}");
                bins[(u * 10.0) as usize] += 1;
                let v = first_sample_phase(i + 1, j);
                sum_xy += u * v;
                sum_x += u;
                sum_xx += u * u;
            }
        }
        let share = (n * n / 10) as f64;
        for (b, &c) in bins.iter().enumerate() {
            assert!((c as f64 - share).abs() < 0.1 * share, "bin {b}: {c}");
        }
        let m = (n * n) as f64;
        let (mean, var) = (sum_x / m, sum_xx / m - (sum_x / m).powi(2));
        let corr = (sum_xy / m - mean * mean) / var;
        assert!(corr.abs() < 0.02, "neighbour correlation {corr}");
    }
}
