//! Classified coarse levels: for one TF family, per voxel of every pyramid level above 0 and
//! per basis i, the means over the voxel's level-0 footprint of the basis' extinction σᵢ(v)
//! and of σᵢ(v)·cᵢ(v) (`compute.rs`), kept in their own file beside the family's POFs
//! (`pof::classes_path`; format in `file.rs`). A coarse brick is then drawn from what its
//! footprint shows, not by classifying the mean of its values: a thin shell under a narrow
//! TF band no longer averages into air. Both means are linear in the weights k, so
//! Σ kᵢσ̄ᵢ and Σ kᵢ(σᵢcᵢ)‾ are exactly the footprint means of the weighted family: any `--k`
//! is drawn from the same file without recomputing it (`frame_channels`). So are the
//! covariances of the σᵢ over the footprint also kept, from which the frame takes the
//! footprint's variance of σ and
//! draws less than the mean extinction where opaque and clear voxels share a footprint.
//! And per basis the footprint mean of σᵢ(v)·∇v, the normal a shaded frame lights a coarse
//! level by (`frame_normals`; kept apart, so unshaded frames do not read them): the gradient
//! of a coarse level's own σ follows where a thin shell crosses its coarse voxels and draws
//! terraces (wood-grain rings, in a supersampled image too), while the mean of the fine
//! gradients where the TF shows them keeps the surface's orientation, linear in k as the
//! rest.

mod compute;
mod file;
mod weighted;

pub use compute::{compute, ClassSummary, SUBSAMPLES};
pub use file::ClassLevels;
pub use weighted::WeightedBrick;

/// The path, in voxels of the level drawn, over which a coarse voxel's variance of σ is
/// taken to act (`frame_channels`' `length` is this many of its voxels): the pixel's rays
/// cross a thin structure over several voxels, not one. Measured on CThead at 64², two
/// views, against the 4×4-supersampled reference (docs/PERFORMANCE.md): 1 → 30.2 dB at
/// level 1, 4 → 31.8, 8 → 32.8, 16 → 33.3 (the best of 8–32 at levels 1 and 2 in both
/// views), 64 → 31.3; 0 (plain means) 29.2.
pub const VARIANCE_PATH_VOXELS: f32 = 16.0;

/// Values stored per voxel and basis: σ̄ᵢ and the three channels of (σᵢcᵢ)‾.
pub const CHANNELS: usize = 4;

/// Channels per stored voxel for a family of `bases` bases: `CHANNELS` per basis, then the
/// covariances (σᵢσⱼ)‾ − σ̄ᵢσ̄ⱼ for i ≤ j (row by row), which make the variance of any
/// weighted σ = Σ kᵢσᵢ over the footprint a quadratic form in k.
pub fn channels(bases: usize) -> usize {
    CHANNELS * bases + bases * (bases + 1) / 2
}

/// Values stored per voxel and basis for the shading normal: the three components of
/// (σᵢ∇v)‾, ∇v in level-0 voxel units.
pub const NORMAL_CHANNELS: usize = 3;

/// Where basis `i`'s `NORMAL_CHANNELS` follow the `channels` of a family of `bases` bases
/// (in `compute`'s sums and a record as written).
pub fn normal_channel(bases: usize, i: usize) -> usize {
    channels(bases) + NORMAL_CHANNELS * i
}

/// Channels `compute` sums per voxel: `channels`, then the normals.
pub fn summed_channels(bases: usize) -> usize {
    normal_channel(bases, bases)
}

/// The 4 channels a frame draws a coarse brick with (channel-major, `voxels` each), from a
/// record's channels `stored` (`channels`, channel-major) and the weights `k`: the
/// footprint's mean μ = Σ kᵢσ̄ᵢ and variance v = Σᵢⱼ kᵢkⱼ cov(σᵢ, σⱼ) of the weighted
/// extinction give the extinction drawn, μ·ln(1 + r)/r with r = `length`·v/μ, then the
/// colour channels Σ kᵢ(σᵢcᵢ)‾ scaled alike. That is −ln E[exp(−σL)]/L for σ gamma-
/// distributed with that mean and variance over a path of `length` world units: a footprint
/// of opaque and clear voxels lets more light through than its mean extinction says
/// (transmittance is convex in σ), and a uniform one (v = 0) is drawn at its mean. Every
/// input is exact under any k (no recompute); `length` 0 draws the plain means. The one
/// place the weights meet the classified levels.
pub fn frame_channels(stored: &[f32], voxels: usize, k: &[f32], length: f32) -> Vec<f32> {
    let nb = k.len();
    let at = |ch: usize, v: usize| stored[ch * voxels + v];
    let mut out = vec![0f32; CHANNELS * voxels];
    for v in 0..voxels {
        let mut mean = [0f32; CHANNELS];
        for (i, &ki) in k.iter().enumerate() {
            if ki != 0.0 {
                for ch in 0..CHANNELS {
                    mean[ch] += ki * at(i * CHANNELS + ch, v);
                }
            }
        }
        let mu = mean[0];
        let mut scale = 1.0;
        if length > 0.0 && mu > 0.0 {
            let mut var = 0f32;
            let mut m = CHANNELS * nb;
            for i in 0..nb {
                for j in i..nb {
                    let w = if i == j { 1.0 } else { 2.0 };
                    var += w * k[i] * k[j] * at(m, v);
                    m += 1;
                }
            }
            let r = length * var.max(0.0) / mu;
            if r > 0.0 {
                scale = r.ln_1p() / r;
            }
        }
        for ch in 0..CHANNELS {
            out[ch * voxels + v] = mean[ch] * scale;
        }
    }
    out
}

/// The shading normal per voxel (three components, then 0) under weights `k`, from a
/// record's normals `stored` (`NORMAL_CHANNELS` per basis, channel-major, `voxels` each):
/// Σ kᵢ(σᵢ∇v)‾, unscaled (only its direction lights), exact under any k.
pub fn frame_normals(stored: &[f32], voxels: usize, k: &[f32]) -> Vec<[f32; 4]> {
    let mut out = vec![[0f32; 4]; voxels];
    for (i, &ki) in k.iter().enumerate() {
        if ki != 0.0 {
            for (a, ch) in stored[i * NORMAL_CHANNELS * voxels..]
                .chunks_exact(voxels)
                .take(NORMAL_CHANNELS)
                .enumerate()
            {
                for (o, &g) in out.iter_mut().zip(ch) {
                    o[a] += ki * g;
                }
            }
        }
    }
    out
}
