//! The tables of a family on a store's value axis: per-basis extinction and colour, built
//! once per store and family, and range minima over a table.

use super::{Member, TfFamily};
use pofvol_bricks::{Dtype, Header};

/// Fewest table entries over an integer volume's value range.
pub const MIN_INTEGER_ENTRIES: usize = 1024;

/// Bins of the table over a float volume's value range.
pub const F32_TABLE_BINS: usize = 4096;

/// The value axis of the tables: entry e is at value `lo + e / scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableAxis {
    /// Value of entry 0.
    pub lo: f32,
    /// Entries per unit of value.
    pub scale: f32,
    /// Number of entries (≥ 2).
    pub len: usize,
}

impl TableAxis {
    /// The axis for a store: integer types get at least `MIN_INTEGER_ENTRIES` entries over
    /// the store's value range, a whole number per value (casters read the nearest entry,
    /// so this bounds the value error by 1/(2·scale)); floats get `F32_TABLE_BINS`.
    pub fn for_store(h: &Header) -> TableAxis {
        let (lo, hi) = (h.value_min as f64, h.value_max as f64);
        match h.dtype {
            Dtype::U8 | Dtype::U16 | Dtype::I16 => {
                let range = (hi - lo).max(1.0);
                let scale = (MIN_INTEGER_ENTRIES as f64 / range).ceil().clamp(1.0, 16.0);
                TableAxis {
                    lo: lo as f32,
                    scale: scale as f32,
                    len: (range * scale) as usize + 1,
                }
            }
            Dtype::F32 => {
                let span = (hi - lo).max(f64::MIN_POSITIVE);
                let len = F32_TABLE_BINS;
                TableAxis {
                    lo: lo as f32,
                    scale: ((len - 1) as f64 / span) as f32,
                    len,
                }
            }
        }
    }

    /// Value of entry `e`.
    pub fn value(&self, e: usize) -> f64 {
        self.lo as f64 + e as f64 / self.scale as f64
    }

    /// Table coordinate of value `v` (fractional, clamped to the table).
    #[inline]
    pub fn coord(&self, v: f32) -> f32 {
        ((v - self.lo) * self.scale).clamp(0.0, (self.len - 1) as f32)
    }

    /// Entries that values in [vmin, vmax] interpolate between.
    pub fn entry_range(&self, vmin: f32, vmax: f32) -> (usize, usize) {
        let a = self.coord(vmin).floor() as usize;
        let b = (self.coord(vmax).ceil() as usize).min(self.len - 1);
        (a, b)
    }
}

/// Per-basis extinction σᵢ and colour tabulated on one axis: built once per store and family.
#[derive(Clone, Debug)]
pub struct BasisTables {
    /// The value axis.
    pub axis: TableAxis,
    /// σᵢ per entry, per basis.
    pub sigma: Vec<Vec<f32>>,
    /// Colour per entry, per basis.
    pub color: Vec<Vec<[f32; 3]>>,
    /// Per basis, prefix counts of entries with σᵢ > 0 (emptiness of a value range in O(1)).
    nonzero_prefix: Vec<Vec<u32>>,
}

impl BasisTables {
    /// Tabulates `tf` on `axis`.
    pub fn new(tf: &TfFamily, axis: TableAxis) -> BasisTables {
        let mut sigma = Vec::new();
        let mut color = Vec::new();
        let mut nonzero_prefix = Vec::new();
        for b in &tf.bases {
            let s: Vec<f32> = (0..axis.len)
                .map(|e| b.sigma_at(axis.value(e)) as f32)
                .collect();
            let c: Vec<[f32; 3]> = (0..axis.len)
                .map(|e| b.color_at(axis.value(e)).map(|x| x as f32))
                .collect();
            let mut pre = Vec::with_capacity(axis.len + 1);
            pre.push(0u32);
            for &x in &s {
                pre.push(pre.last().unwrap() + (x > 0.0) as u32);
            }
            sigma.push(s);
            color.push(c);
            nonzero_prefix.push(pre);
        }
        BasisTables {
            axis,
            sigma,
            color,
            nonzero_prefix,
        }
    }

    /// Number of bases.
    pub fn bases(&self) -> usize {
        self.sigma.len()
    }

    /// Whether basis `i` has zero extinction for every value in [vmin, vmax].
    pub fn basis_empty(&self, i: usize, vmin: f32, vmax: f32) -> bool {
        let (a, b) = self.axis.entry_range(vmin, vmax);
        let p = &self.nonzero_prefix[i];
        p[b + 1] == p[a]
    }

    /// The member of the family with weights `k`, on these tables.
    pub fn member<'a>(&'a self, k: &'a [f64]) -> Member<'a> {
        Member::new(self, k)
    }
}

/// Range minima of a table in O(1) (a sparse table): per-basis σ for the POF precompute,
/// per-sample optical depth for the culling pass.
#[derive(Clone, Debug)]
pub struct RangeMin {
    levels: Vec<Vec<f32>>,
}

impl RangeMin {
    /// Builds the sparse table of `values`.
    pub fn new(values: &[f32]) -> RangeMin {
        let mut levels = vec![values.to_vec()];
        let mut w = 1;
        while 2 * w <= values.len() {
            let prev = levels.last().unwrap();
            let next: Vec<f32> = (0..=values.len() - 2 * w)
                .map(|i| prev[i].min(prev[i + w]))
                .collect();
            levels.push(next);
            w *= 2;
        }
        RangeMin { levels }
    }

    /// min of values[a..=b].
    pub fn min(&self, a: usize, b: usize) -> f32 {
        let len = b - a + 1;
        let k = (usize::BITS - 1 - len.leading_zeros()) as usize;
        let l = &self.levels[k];
        l[a].min(l[b + 1 - (1 << k)])
    }
}
