//! Which process owns which brick: a static split of every level's bricks along a
//! space-filling curve into contiguous runs of equal cost (the paper's distribution).

use crate::error::Result;
use pofvol_bricks::{Curve, Store};
use std::sync::OnceLock;

/// The owner of every brick of every level, for `parts` processes.
pub struct Split {
    parts: usize,
    curve: Curve,
    counts: Vec<[u32; 3]>,
    /// Per level, the owner of each brick id, computed on the level's first use.
    owner: Vec<OnceLock<Vec<u16>>>,
}

impl Split {
    /// A split of `store`'s bricks over `parts` processes (1..=65535) along `curve`.
    pub fn new(store: &Store, parts: usize, curve: Curve) -> Split {
        assert!((1..=u16::MAX as usize).contains(&parts), "1..=65535 parts");
        let counts = (0..store.levels())
            .map(|l| store.level_grid(l).counts)
            .collect::<Vec<_>>();
        Split {
            parts,
            curve,
            owner: counts.iter().map(|_| OnceLock::new()).collect(),
            counts,
        }
    }

    /// Number of processes.
    pub fn parts(&self) -> usize {
        self.parts
    }

    /// The process owning brick `id` of `level`.
    pub fn owner(&self, store: &Store, level: u8, id: u32) -> Result<u16> {
        let l = level as usize;
        if let Some(o) = self.owner[l].get() {
            return Ok(o[id as usize]);
        }
        let o = self.level_owners(store, l)?;
        Ok(self.owner[l].get_or_init(|| o)[id as usize])
    }

    /// Level `l`'s owners: bricks in curve order, each costing its owned voxels unless it
    /// is empty in every TF's eyes (constant at the volume's least value: air), cut into
    /// `parts` runs of equal cost. A brick goes to the run holding the midpoint of its
    /// cost, so empty bricks follow their predecessor on the curve.
    fn level_owners(&self, store: &Store, l: usize) -> Result<Vec<u16>> {
        let index = store.level(l)?;
        let grid = *index.grid();
        let floor = store.header().value_min;
        let order = self.curve.order(self.counts[l]);
        let cost = |id: u32| -> f64 {
            let e = index.entry(id);
            if e.max <= floor {
                return 0.0;
            }
            let c = grid.coords(id);
            let o = grid.origin(c);
            let d = index.dims();
            (0..3)
                .map(|a| (d[a].min(o[a] + grid.brick as u64) - o[a]) as f64)
                .product()
        };
        let total: f64 = order.iter().map(|&id| cost(id)).sum();
        let mut owner = vec![0u16; grid.len()];
        let mut before = 0.0;
        let parts = self.parts as f64;
        for &id in &order {
            let c = cost(id);
            let mid = before + c / 2.0;
            let part = if total > 0.0 {
                ((mid / total * parts) as usize).min(self.parts - 1)
            } else {
                0
            };
            owner[id as usize] = part as u16;
            before += c;
        }
        Ok(owner)
    }
}
