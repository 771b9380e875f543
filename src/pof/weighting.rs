//! How a frame weights a brick's POF bases: what every POF lookup is asked under.

use super::Combine;

/// A frame's weighting of the POF bases: the weights kᵢ (one per basis of the family) and
/// how the bases' minima combine under them.
#[derive(Clone, Copy, Debug)]
pub struct PofWeighting<'a> {
    /// The frame's weights, one per basis.
    pub k: &'a [f64],
    /// How the bases' POFs combine.
    pub combine: Combine,
}
