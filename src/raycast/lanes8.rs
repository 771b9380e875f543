//! The SIMD caster's lane primitives in 8 `wide::f32x8` lanes, compiled on every build
//! (`lanes16.rs` has them in 16 AVX-512 lanes): the per-block constants, masks as vectors,
//! and the gathers of corners, table entries and accumulators that the packet loop
//! (`kernel.rs`, written once for both widths) is made of.

use super::kernel::PacketLoop;
use crate::composite::PixelAcc;
use crate::sampler::{Sampler, VoxelData, MACRO_SHIFT};
use crate::shading::Shading;
use crate::simd::wide8::{
    gather, gather_entries, gather_i32, gather_pair_rows_u16, gather_pair_u16, gather_quad_pairs,
    LANES,
};
use crate::simd::Lanes;
use crate::tf::FrameTable;
use wide::{f32x8, i32x8, CmpEq, CmpLt};

impl PacketLoop for f32x8 {
    type Block<'a> = BlockLanes8<'a>;
    type Mask = f32x8;
    type Cell = [i32x8; 3];
    const READS_EVERY_LANE: bool = true;

    #[inline(always)]
    fn block<'a>(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> BlockLanes8<'a> {
        BlockLanes8::new(block, bits, table, shading)
    }
    #[inline(always)]
    fn shading<'b>(block: &'b BlockLanes8<'_>) -> Option<&'b Shading> {
        block.shading
    }
    #[inline(always)]
    fn lanes(n: usize) -> f32x8 {
        <f32x8 as Lanes>::first(n)
    }
    #[inline(always)]
    fn lt(a: f32x8, b: f32x8) -> f32x8 {
        a.cmp_lt(b)
    }
    #[inline(always)]
    fn any(m: f32x8) -> bool {
        m.any()
    }
    #[inline(always)]
    fn count(m: f32x8) -> usize {
        m.move_mask().count_ones() as usize
    }
    #[inline(always)]
    fn select(m: f32x8, t: f32x8, f: f32x8) -> f32x8 {
        m.blend(t, f)
    }
    #[inline(always)]
    fn add_where(a: f32x8, m: f32x8, b: f32x8) -> f32x8 {
        m.blend(a + b, a)
    }
    #[inline(always)]
    fn mul_where(a: f32x8, m: f32x8, b: f32x8) -> f32x8 {
        m.blend(a * b, a)
    }
    #[inline(always)]
    fn neg(v: f32x8) -> f32x8 {
        v ^ f32x8::splat(-0.0)
    }
    #[inline(always)]
    fn sqrt(v: f32x8) -> f32x8 {
        v.sqrt()
    }
    #[inline(always)]
    fn abs(v: f32x8) -> f32x8 {
        v.abs()
    }
    #[inline(always)]
    fn reduce_add(v: f32x8) -> f32 {
        v.reduce_add()
    }
    #[inline(always)]
    fn load_acc(accs: &[usize], acc: &[PixelAcc]) -> [f32x8; 4] {
        let mut state = [[1f32; LANES]; 4];
        for (l, &a) in accs.iter().enumerate() {
            let p = acc[a];
            for ch in 0..3 {
                state[ch][l] = p.rgb[ch];
            }
            state[3][l] = p.t;
        }
        state.map(f32x8::from)
    }
    #[inline(always)]
    fn store_acc(v: [f32x8; 4], accs: &[usize], acc: &mut [PixelAcc]) {
        let v = v.map(|v| v.to_array());
        for (l, &a) in accs.iter().enumerate() {
            acc[a] = PixelAcc {
                rgb: [v[0][l], v[1][l], v[2][l]],
                t: v[3][l],
            };
        }
    }
    #[inline(always)]
    fn locate(block: &BlockLanes8<'_>, p: &[f32x8; 3]) -> ([f32x8; 3], [i32x8; 3]) {
        block.locate(p)
    }
    #[inline(always)]
    fn occupied(block: &BlockLanes8<'_>, cell: &[i32x8; 3]) -> f32x8 {
        block.occupied(cell)
    }
    #[inline(always)]
    fn macro_cell(block: &BlockLanes8<'_>, cell: &[i32x8; 3]) -> [f32x8; 3] {
        cell.map(|i| ((i - block.apron) >> MACRO_SHIFT).round_float())
    }
    #[inline(always)]
    fn eq_mask(a: f32x8, b: f32x8) -> f32x8 {
        a.cmp_eq(b)
    }
    #[inline(always)]
    fn corners(block: &BlockLanes8<'_>, cell: &[i32x8; 3], _occupied: f32x8) -> [f32x8; 8] {
        // Unmasked: `wide` gathers every lane (each index is in the block).
        block.corners(cell)
    }
    #[inline(always)]
    fn entries(block: &BlockLanes8<'_>, value: f32x8, _occupied: f32x8) -> [f32x8; 4] {
        block.entries(value)
    }
    #[inline(always)]
    fn max_plain(a: f32x8, b: f32x8) -> f32x8 {
        a.fast_max(b)
    }
    #[inline(always)]
    fn min_plain(a: f32x8, b: f32x8) -> f32x8 {
        a.fast_min(b)
    }
    #[inline(always)]
    fn pow2(k: f32x8) -> f32x8 {
        bytemuck::cast((k.trunc_int() + i32x8::splat(127)) << 23_i32)
    }
    #[inline(always)]
    fn record_pair(records: &[[f32; 4]], e: f32x8, _m: f32x8) -> [[f32x8; 4]; 2] {
        let top = f32x8::splat((records.len() / 2 - 1) as f32);
        let e = e.fast_max(f32x8::ZERO).fast_min(top).trunc_int();
        // SAFETY: each pair index is clamped into `records` just above (unmasked: every lane
        // reads).
        let [a0, a1, a2, a3, b0, b1, b2, b3] = unsafe { gather_quad_pairs(records, e) };
        [[a0, a1, a2, a3], [b0, b1, b2, b3]]
    }
    #[inline(always)]
    fn pair(
        block: &BlockLanes8<'_>,
        cell: &[i32x8; 3],
        d: [i32; 3],
        _occupied: f32x8,
    ) -> [f32x8; 2] {
        // Unmasked: every index is clamped into the block.
        block.pair(cell, d)
    }
}

/// What every ray through one block needs, splat once per block, for 8 lanes.
pub(crate) struct BlockLanes8<'a> {
    block: &'a Sampler<'a>,
    table: &'a FrameTable,
    shading: Option<&'a Shading>,
    base: [f32x8; 3],
    scale: f32x8,
    maxf: [f32x8; 3],
    strides: [i32; 2],
    table_axis: [f32x8; 3],
    apron: i32x8,
    cells_max: i32x8,
    cell_stride: [i32; 3],
    /// The macro-cell mask as two 32-bit words, where it fits in 64 bits.
    words: Option<[i32x8; 2]>,
}

impl<'a> BlockLanes8<'a> {
    /// The constants for `block`; `bits` is its macro-cell mask, where it fits in 64 bits.
    fn new(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> BlockLanes8<'a> {
        // The gathers below read unchecked: their indices are clamped into `block.size` and
        // the table, which this makes sound.
        block.assert_layout();
        assert!(table.axis.len >= 1 && table.entries.len() >= table.axis.len);
        let axis = table.axis;
        BlockLanes8 {
            block,
            table,
            shading,
            base: block.place.base.map(f32x8::splat),
            scale: f32x8::splat(block.place.scale),
            maxf: block.size.map(|s| f32x8::splat((s - 2) as f32)),
            strides: [block.size[0] as i32, (block.size[0] * block.size[1]) as i32],
            table_axis: [
                f32x8::splat(axis.lo),
                f32x8::splat(axis.scale),
                f32x8::splat((axis.len - 1) as f32),
            ],
            apron: i32x8::splat(block.apron()),
            cells_max: i32x8::splat(block.cells.max(1) as i32 - 1),
            cell_stride: [1, block.cells as i32, (block.cells * block.cells) as i32],
            words: bits.map(|b| {
                [
                    i32x8::splat(b as u32 as i32),
                    i32x8::splat((b >> 32) as u32 as i32),
                ]
            }),
        }
    }

    /// Each lane's voxel cell (clamped so every corner is in the block) and its fractions.
    #[inline(always)]
    fn locate(&self, p: &[f32x8; 3]) -> ([f32x8; 3], [i32x8; 3]) {
        let zero = f32x8::ZERO;
        let mut fr = [zero; 3];
        let mut ia = [i32x8::ZERO; 3];
        for ax in 0..3 {
            let l = p[ax] * self.scale - self.base[ax];
            // The bare max and min: `wide`'s max and min differ from them only where their
            // second operand is NaN, and these bounds never are; so is the truncation, whose
            // guards (NaN, out of range) cannot fire on a value in [0, size − 2].
            let fl = l.floor().fast_max(zero).fast_min(self.maxf[ax]);
            fr[ax] = l - fl;
            ia[ax] = fl.fast_trunc_int();
        }
        (fr, ia)
    }

    /// The lanes whose macro cell this frame's table can see, as a lane mask.
    #[inline(always)]
    fn occupied(&self, ia: &[i32x8; 3]) -> f32x8 {
        if self.block.occupied.is_empty() {
            return <f32x8 as Lanes>::first(LANES);
        }
        // The macro cell of the voxels each sample reads (Sampler::occupied_cell).
        let cells = ia.map(|i| (i - self.apron) >> MACRO_SHIFT);
        match self.words {
            // One bit per cell in registers: a shift, not a gather. Bit x + 4y + 16z
            // (`CastMask::bits`); a lane taking a sample reads voxels of its own brick, so
            // its cell is in range unclamped, and other lanes' bits are masked off.
            Some([lo, hi]) => {
                let cell = cells[0] + (cells[1] << 2_i32) + (cells[2] << 4_i32);
                let word = cell.cmp_lt(i32x8::splat(32)).blend(lo, hi);
                bytemuck::cast(
                    ((word >> (cell & i32x8::splat(31))) & i32x8::splat(1)).cmp_eq(i32x8::splat(1)),
                )
            }
            // Clamped: this gather reads memory for every lane.
            None => {
                let mut cell = i32x8::ZERO;
                for (c, stride) in cells.into_iter().zip(self.cell_stride) {
                    cell += c.max(i32x8::ZERO).min(self.cells_max) * i32x8::splat(stride);
                }
                // SAFETY: each axis' cell is clamped to [0, cells − 1] and `occupied` holds
                // cells³ entries (`Sampler::assert_layout` in `new`).
                bytemuck::cast(unsafe { gather_i32(self.block.occupied, cell) })
            }
        }
    }

    /// The 8 corners of every lane's cell.
    #[inline(always)]
    fn corners(&self, ia: &[i32x8; 3]) -> [f32x8; 8] {
        let [sy, sz] = self.strides;
        let idx = ia[0] + ia[1] * i32x8::splat(sy) + ia[2] * i32x8::splat(sz);
        // Each axis index is clamped to [0, size − 2], so every corner is in the block.
        let at = |off: i32| idx + i32x8::splat(off);
        match self.block.data {
            VoxelData::Wide(d) => {
                // SAFETY: every corner is inside the block (above), which `d` holds
                // (`Sampler::assert_layout` in `new`).
                [0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1]
                    .map(|off| unsafe { gather(d, at(off)) })
            }
            VoxelData::Narrow { values, offset } => {
                let mut c = [f32x8::ZERO; 8];
                // Each of the four voxels and its X neighbour (x ≤ size − 2), as
                // VoxelData::get.
                // SAFETY: x ≤ size − 2, so every voxel and its neighbour are in the block,
                // which `values` holds (`Sampler::assert_layout` in `new`).
                let pairs = unsafe { gather_pair_rows_u16(values, idx, [0, sy, sz, sy + sz]) };
                for (k, (x0, x1)) in pairs.into_iter().enumerate() {
                    c[2 * k] = x0 + f32x8::splat(offset);
                    c[2 * k + 1] = x1 + f32x8::splat(offset);
                }
                c
            }
        }
    }

    /// The voxels at (x, y, z) and (x + 1, y, z) near every lane's cell (`PacketLoop::pair`).
    #[inline(always)]
    fn pair(&self, ia: &[i32x8; 3], d: [i32; 3]) -> [f32x8; 2] {
        let s = self.block.size.map(|s| s as i32);
        let [sy, sz] = self.strides;
        let at = |a: usize, top: i32| {
            (ia[a] + i32x8::splat(d[a]))
                .max(i32x8::ZERO)
                .min(i32x8::splat(top))
        };
        let idx = at(0, s[0] - 2)
            + at(1, s[1] - 1) * i32x8::splat(sy)
            + at(2, s[2] - 1) * i32x8::splat(sz);
        match self.block.data {
            VoxelData::Wide(v) => {
                // SAFETY: x is clamped to [0, size − 2] and y, z into the block, so idx and
                // idx + 1 are in the block, which the data holds (`assert_layout`).
                unsafe { [gather(v, idx), gather(v, idx + i32x8::splat(1))] }
            }
            VoxelData::Narrow { values, offset } => {
                // SAFETY: as above.
                let (x0, x1) = unsafe { gather_pair_u16(values, idx) };
                [x0 + f32x8::splat(offset), x1 + f32x8::splat(offset)]
            }
        }
    }

    /// The table entries (transmittance, r, g, b) nearest `value`.
    #[inline(always)]
    fn entries(&self, value: f32x8) -> [f32x8; 4] {
        // Nearest table entry, as FrameTable::index; clamped to [0, len − 1] first.
        let [tlo, tscale, tmax] = self.table_axis;
        // The bare max and min and truncation, exact here as in `locate`.
        let u = ((value - tlo) * tscale)
            .fast_max(f32x8::ZERO)
            .fast_min(tmax)
            + f32x8::splat(0.5);
        // SAFETY: u is clamped to [0.5, len − 0.5], so its truncation is in the table
        // (`new` checks the table holds `len` entries).
        unsafe { gather_entries(&self.table.entries, u.fast_trunc_int()) }
    }
}
