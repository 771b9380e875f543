//! What `Classify::Auto` chooses, per basis and frame.
//!
//! Post-classification's error at a step grows with the TF's sharpness against the data's
//! change per step (its midpoint error carries τ″·s′²), pre-integration's does not; on
//! smooth ramps and plateaus post is ahead at every step (docs/PERFORMANCE.md, pre-integration),
//! because there the error left is the data curving between samples. What post misses is a
//! feature narrower than the value change across one step: an opacity peak that a ray steps
//! over. So a basis asks for pre-integration when its narrowest peak — full width at half its
//! maximum, between the points where the opacity falls to half on either side — is narrower
//! than a fraction (`PEAK_PER_STEP`) of the value change one step makes in the data it shows.
//! Ramps up to a plateau that runs to the end of the range are not peaks (a sample on the
//! plateau sees it). The shipped TFs' narrowest peaks (CThead's skin plateau: 300 values at
//! half maximum, ~2 voxels of its boundaries' change) stay post-classified up to step 8.

use super::{Basis, BasisTables, Classify, TableAxis, WeightedFamily};
use crate::error::Result;
use pofvol_bricks::Store;

/// The value change per voxel of the data a basis shows: this quantile (over the bricks the
/// basis is not empty in) of a brick's value range over its edge in voxels. A high one: the
/// boundaries where a peak is stepped over are the steep places.
pub const CHANGE_QUANTILE: f64 = 0.9;

/// Pre-integration when a peak is narrower than this fraction of one step's value change.
/// Measured (docs/PERFORMANCE.md): post is still ahead of pre on CThead's skin plateau at
/// step 4, where the peak is half of one step's change; a 1%-wide spike is a fifth of it at
/// step 1, and there post misses it between samples.
pub const PEAK_PER_STEP: f64 = 0.25;

/// The full width at half maximum of `b`'s narrowest opacity peak, in value units; `None`
/// when it has none (no maximum with the opacity falling to half of it on both sides).
pub fn narrowest_peak(b: &Basis) -> Option<f64> {
    let p = &b.opacity;
    let at = |i: usize| p[i].1;
    let mut best: Option<f64> = None;
    let mut i = 0;
    while i < p.len() {
        // A run of equal opacity [i, j] that is a local maximum.
        let mut j = i;
        while j + 1 < p.len() && at(j + 1) == at(i) {
            j += 1;
        }
        let top = at(i);
        let left_lower = i == 0 || at(i - 1) < top;
        let right_lower = j + 1 == p.len() || at(j + 1) < top;
        if top > 0.0 && left_lower && right_lower {
            let half = 0.5 * top;
            // Where the opacity falls to half on each side, between the points around it;
            // none on a side where it stays above half to the end of the points (the range
            // the TF covers): a ramp to a plateau there, not a peak.
            let left = (0..i).rev().find(|&k| at(k) <= half).map(|k| {
                let (a, c) = (p[k], p[k + 1]);
                a.0 + (c.0 - a.0) * (half - a.1) / (c.1 - a.1)
            });
            let right = (j + 1..p.len()).find(|&k| at(k) <= half).map(|k| {
                let (a, c) = (p[k - 1], p[k]);
                a.0 + (c.0 - a.0) * (a.1 - half) / (a.1 - c.1)
            });
            if let (Some(l), Some(r)) = (left, right) {
                best = Some(best.map_or(r - l, |b: f64| b.min(r - l)));
            }
        }
        i = j + 1;
    }
    best
}

/// The value change per voxel of data with these bricks' (min, max) ranges and edge
/// `brick` voxels, at `CHANGE_QUANTILE`; 0 for no bricks.
pub fn change_per_voxel(ranges: impl Iterator<Item = (f32, f32)>, brick: u32) -> f64 {
    let mut d: Vec<f64> = ranges
        .map(|(lo, hi)| (hi - lo).max(0.0) as f64 / brick.max(1) as f64)
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    d[((d.len() - 1) as f64 * CHANGE_QUANTILE).round() as usize]
}

/// Per basis of `member`'s family, under its weights: whether it asks for pre-integration
/// at `step` voxels a sample, given `change(i)`, the value change per voxel of the data
/// basis i shows.
pub fn bases_wanting_pre(
    member: WeightedFamily,
    step: f64,
    change: impl Fn(usize) -> f64,
) -> Vec<bool> {
    let WeightedFamily {
        family: tf,
        weights: k,
    } = member;
    tf.bases
        .iter()
        .enumerate()
        .map(|(i, b)| {
            k.get(i).is_some_and(|&w| w > 0.0)
                && narrowest_peak(b).is_some_and(|w| w < PEAK_PER_STEP * step * change(i))
        })
        .collect()
}

/// The frame's classification from its bases' wishes: one table per frame, so pre as soon
/// as one weighted basis asks for it.
pub fn frame_choice(wants: &[bool]) -> Classify {
    if wants.iter().any(|&w| w) {
        Classify::Pre
    } else {
        Classify::Post
    }
}

/// `Classify::Auto` resolved for one frame of `store` under `member`, at `step`
/// voxels (units of the smallest spacing) a sample: `Pre` where a weighted basis' narrowest
/// peak is narrower than the value change of one step in the level-0 bricks it shows,
/// `Post` otherwise. Other settings are returned as they are.
pub fn resolve(
    classify: Classify,
    store: &Store,
    member: WeightedFamily,
    step: f64,
) -> Result<Classify> {
    if classify != Classify::Auto {
        return Ok(classify);
    }
    let tf = member.family;
    // Most families have no peak at all: then no brick needs reading.
    if tf.bases.iter().all(|b| narrowest_peak(b).is_none()) {
        return Ok(Classify::Post);
    }
    let tables = BasisTables::new(tf, TableAxis::for_store(store.header()));
    // The choice reads level 0's index; a frame that draws only coarse levels must not fail
    // on a level-0 index it never uses (that frame's errors are its own levels'), so an
    // unreadable level 0 leaves the choice at post.
    let Ok(level0) = store.level(0) else {
        return Ok(Classify::Post);
    };
    let entries = level0.entries();
    let brick = store.grid().brick;
    let change = |i: usize| {
        let shown = entries
            .iter()
            .filter(|e| !tables.basis_empty(i, e.min, e.max))
            .map(|e| (e.min, e.max));
        change_per_voxel(shown, brick)
    };
    Ok(frame_choice(&bases_wanting_pre(member, step, change)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tf::TfFamily;

    fn basis(opacity: &[(f64, f64)]) -> Basis {
        Basis {
            name: "b".into(),
            opacity: opacity.to_vec(),
            color: vec![(0.0, [1.0; 3])],
        }
    }

    #[test]
    fn a_spike_is_a_peak_and_a_ramp_to_a_plateau_is_not() {
        // A triangle 40 wide: half maximum 20 wide.
        let spike = basis(&[(1000.0, 0.0), (1020.0, 0.9), (1040.0, 0.0)]);
        assert!((narrowest_peak(&spike).unwrap() - 20.0).abs() < 1e-9);
        // A plateau with ramps (the shipped skin): half-max crossings at 950 and 1250.
        let skin = basis(&[(900.0, 0.0), (1000.0, 0.05), (1200.0, 0.05), (1300.0, 0.0)]);
        assert!((narrowest_peak(&skin).unwrap() - 300.0).abs() < 1e-9);
        // A ramp to a plateau that runs to the end (the shipped bone): no peak.
        let bone = basis(&[(1400.0, 0.0), (2000.0, 0.8), (3272.0, 0.8)]);
        assert_eq!(narrowest_peak(&bone), None);
        // The narrower of two peaks.
        let two = basis(&[
            (0.0, 0.0),
            (50.0, 0.5),
            (100.0, 0.0),
            (200.0, 0.0),
            (202.0, 0.4),
            (204.0, 0.0),
        ]);
        assert!((narrowest_peak(&two).unwrap() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn only_weighted_narrow_peaks_ask_for_pre() {
        let tf = TfFamily {
            bases: vec![
                basis(&[(1000.0, 0.0), (1020.0, 0.9), (1040.0, 0.0)]),
                basis(&[(1400.0, 0.0), (2000.0, 0.8), (3272.0, 0.8)]),
            ],
            weights: vec![1.0, 1.0],
        };
        // 120 values a voxel: the 20-wide spike is under a quarter of a step's change at
        // step 1 (30), not at step 0.5 (15).
        assert_eq!(
            bases_wanting_pre(WeightedFamily::new(&tf, &[1.0, 1.0]), 1.0, |_| 120.0),
            [true, false]
        );
        assert_eq!(
            bases_wanting_pre(WeightedFamily::new(&tf, &[1.0, 1.0]), 0.5, |_| 120.0),
            [false, false]
        );
        assert_eq!(
            bases_wanting_pre(WeightedFamily::new(&tf, &[0.0, 1.0]), 1.0, |_| 120.0),
            [false, false]
        );
        assert_eq!(frame_choice(&[false, true]), Classify::Pre);
        assert_eq!(frame_choice(&[false, false]), Classify::Post);
        let d = change_per_voxel([(0.0, 16.0), (0.0, 160.0), (5.0, 5.0)].into_iter(), 16);
        assert_eq!(d, 10.0);
    }
}
