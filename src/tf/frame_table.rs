//! The table one frame samples, for the frame's weights and step.

use super::{RangeMin, SegmentTable, TableAxis};

/// The table one frame samples: per entry (transmittance, premultiplied r, g, b) of one
/// sample, for the frame's weights and step.
#[derive(Clone, Debug)]
pub struct FrameTable {
    /// The value axis.
    pub axis: TableAxis,
    /// (exp(−σΔ), αr, αg, αb) per entry.
    pub entries: Vec<[f32; 4]>,
    /// Prefix counts of entries that attenuate (transmittance < 1).
    pub(super) opaque_prefix: Vec<u32>,
    /// Range minima of each entry's optical depth per sample, as the renderer accumulates
    /// it, less a margin for float rounding (`min_sample_depth`). Built on first use: only
    /// POF culling asks, and a frame without it need not pay for a log and a sparse table.
    pub(super) depth: std::sync::OnceLock<RangeMin>,
    /// With pre-integrated classification, the segment table the casters draw with instead
    /// of `entries` (which then serve only as post-classified samples' values elsewhere).
    pub pre: Option<SegmentTable>,
}

impl FrameTable {
    /// The table of `entries` on `axis`, post-classified (no segment table yet).
    pub(super) fn from_entries(axis: TableAxis, entries: Vec<[f32; 4]>) -> FrameTable {
        let mut opaque_prefix = Vec::with_capacity(entries.len() + 1);
        opaque_prefix.push(0u32);
        for e in &entries {
            opaque_prefix.push(opaque_prefix.last().unwrap() + (e[0] < 1.0) as u32);
        }
        FrameTable {
            axis,
            entries,
            opaque_prefix,
            depth: std::sync::OnceLock::new(),
            pre: None,
        }
    }

    /// This table drawing segments pre-integrated through `pre` (same axis).
    pub fn with_pre(mut self, pre: SegmentTable) -> FrameTable {
        debug_assert_eq!(pre.records.len(), 2 * self.entries.len());
        self.pre = Some(pre);
        self
    }

    /// The entry nearest value `v`.
    #[inline]
    pub fn lookup(&self, v: f32) -> [f32; 4] {
        self.entries[self.index(v)]
    }

    /// Index of the entry nearest value `v` (the SIMD caster computes the same in lanes).
    #[inline]
    pub fn index(&self, v: f32) -> usize {
        (self.axis.coord(v) + 0.5) as usize
    }

    /// A lower bound of the optical depth any one sample with a value in [vmin, vmax] adds
    /// to a ray: the least −ln(transmittance) over the entries such values can take, less
    /// 3·10⁻⁷ for the rounding of the f32 products the casters accumulate (each loses at
    /// most ~6·10⁻⁸ of depth). Saturated entries count as 10⁶.
    ///
    /// With pre-integration, 0: a segment's depth depends on its front sample, which may lie
    /// in another brick with any value, so no depth is credited (culling stays conservative).
    pub fn min_sample_depth(&self, vmin: f32, vmax: f32) -> f32 {
        if self.pre.is_some() {
            return 0.0;
        }
        let (a, b) = self.axis.entry_range(vmin, vmax);
        let depth = self.depth.get_or_init(|| {
            let d: Vec<f32> = self
                .entries
                .iter()
                .map(|e| {
                    if e[0] <= 0.0 {
                        1e6
                    } else {
                        ((-(e[0] as f64).ln() - 3e-7).max(0.0) as f32).min(1e6)
                    }
                })
                .collect();
            RangeMin::new(&d)
        });
        depth.min(a, b)
    }

    /// Whether every value in [vmin, vmax] is a transparent sample (skippable); with
    /// pre-integration, whether every segment with both ends in [vmin, vmax] is.
    pub fn transparent(&self, vmin: f32, vmax: f32) -> bool {
        if let Some(pre) = &self.pre {
            return pre.transparent(vmin, vmax);
        }
        let a = self.index(vmin);
        let b = self.index(vmax);
        self.opaque_prefix[b + 1] == self.opaque_prefix[a]
    }
}
