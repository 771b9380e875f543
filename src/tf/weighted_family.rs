//! One member of a family as the exact TF gives it: the family and the frame's weights kᵢ,
//! before any table (what the f64 reference and the classification choice read).

use super::TfFamily;

/// The member with weights `weights` (one per basis) of `family`, untabulated: σ = Σ kᵢσᵢ
/// and colour Σ kᵢσᵢcᵢ / Σ kᵢσᵢ at any value (the contract). A borrowed pair, cheap to copy;
/// its tabulated form is [`Member`](super::Member).
#[derive(Clone, Copy, Debug)]
pub struct WeightedFamily<'a> {
    /// The family's bases.
    pub family: &'a TfFamily,
    /// Weights kᵢ, one per basis.
    pub weights: &'a [f64],
}

impl<'a> WeightedFamily<'a> {
    /// The member of `family` with weights `weights`.
    pub fn new(family: &'a TfFamily, weights: &'a [f64]) -> WeightedFamily<'a> {
        WeightedFamily { family, weights }
    }
}
