//! Classified coarse levels: for one TF family, per voxel of every pyramid level above 0 and
//! per basis i, the means over the voxel's level-0 footprint of the basis' extinction σᵢ(v)
//! and of σᵢ(v)·cᵢ(v) (`compute.rs`), kept in their own file beside the family's POFs
//! (`pof::classes_path`; format in `file.rs`). A coarse brick is then drawn from what its
//! footprint shows, not by classifying the mean of its values: a thin shell under a narrow
//! TF band no longer averages into air. Both means are linear in the weights k, so
//! Σ kᵢσ̄ᵢ and Σ kᵢ(σᵢcᵢ)‾ are exactly the footprint means of the weighted family: any `--k`
//! is drawn from the same file without recomputing it (`frame_channels`).

mod compute;
mod file;

pub use compute::{compute, ClassSummary};
pub use file::ClassLevels;

/// Values stored per voxel and basis: σ̄ᵢ and the three channels of (σᵢcᵢ)‾.
pub const CHANNELS: usize = 4;

/// The 4 channels a frame draws a coarse brick with, from a record's per-basis channels
/// `per_basis` (basis-major, then channel, then voxel; `voxels` per channel) and the weights
/// `k`: σ = Σ kᵢσ̄ᵢ, then Σ kᵢ(σᵢcᵢ)‾ per colour channel (channel-major). The one place the
/// weights meet the classified levels.
pub fn frame_channels(per_basis: &[f32], voxels: usize, k: &[f32]) -> Vec<f32> {
    let mut out = vec![0f32; CHANNELS * voxels];
    for (i, &ki) in k.iter().enumerate() {
        if ki == 0.0 {
            continue;
        }
        for ch in 0..CHANNELS {
            let src = &per_basis[(i * CHANNELS + ch) * voxels..][..voxels];
            let dst = &mut out[ch * voxels..][..voxels];
            for (d, &s) in dst.iter_mut().zip(src) {
                *d += ki * s;
            }
        }
    }
    out
}
