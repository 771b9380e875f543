//! The SIMD caster's packet loop in 8 `wide::f32x8` lanes, compiled on every build
//! (`lanes16.rs` has the same loop in 16 AVX-512 lanes): a packet of 8 rays through one
//! brick, one ray per lane, one sample of every ray per step. Each lane does the scalar
//! caster's operations in the scalar caster's order, so images are the scalar caster's, bit
//! for bit.

use super::packet::{LaneRanges, PacketLoop};
use crate::composite::{PixelAcc, TERMINATE_BELOW};
use crate::sampler::{trilinear, Sampler, VoxelData, MACRO_SHIFT};
use crate::shading::Shading;
use crate::simd::wide8::{gather, gather_entries, gather_i32, gather_pair_u16, LANES};
use crate::simd::Lanes;
use crate::tf::FrameTable;
use wide::{f32x8, i32x8, CmpEq, CmpLt};

impl PacketLoop for f32x8 {
    type Block<'a> = BlockLanes8<'a>;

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
    fn cast_packet(
        block: &BlockLanes8<'_>,
        o: [f32x8; 3],
        s: [f32x8; 3],
        ranges: LaneRanges<f32x8>,
        accs: &[usize],
        acc: &mut [PixelAcc],
    ) -> (u64, usize) {
        block.cast_packet(o, s, ranges, accs, acc)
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
    pub(crate) fn new(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> BlockLanes8<'a> {
        let axis = table.axis;
        BlockLanes8 {
            block,
            table,
            shading,
            base: block.base.map(f32x8::splat),
            scale: f32x8::splat(block.scale),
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
            let fl = l.floor().max(zero).min(self.maxf[ax]);
            fr[ax] = l - fl;
            ia[ax] = fl.trunc_int();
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
                bytemuck::cast(gather_i32(self.block.occupied, cell))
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
                [0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1].map(|off| gather(d, at(off)))
            }
            VoxelData::Narrow { values, offset } => {
                let mut c = [f32x8::ZERO; 8];
                for (k, o) in [0, sy, sz, sy + sz].into_iter().enumerate() {
                    // A voxel and its X neighbour (x ≤ size − 2), as VoxelData::get.
                    let (x0, x1) = gather_pair_u16(values, at(o));
                    c[2 * k] = x0 + f32x8::splat(offset);
                    c[2 * k + 1] = x1 + f32x8::splat(offset);
                }
                c
            }
        }
    }

    /// The table entries (transmittance, r, g, b) of the samples with corners `c` and
    /// fractions `fr`, and the gradient.
    #[inline(always)]
    fn entries(&self, c: &[f32x8; 8], fr: &[f32x8; 3]) -> ([f32x8; 4], [f32x8; 3]) {
        // The same trilinear as the scalar caster, in lanes (the gradient is dropped by
        // the compiler when not shading).
        let (value, grad) = trilinear(c, *fr);
        // Nearest table entry, as FrameTable::index; clamped to [0, len − 1] first.
        let [tlo, tscale, tmax] = self.table_axis;
        let u = ((value - tlo) * tscale).max(f32x8::ZERO).min(tmax) + f32x8::splat(0.5);
        let ei = u.trunc_int();
        (gather_entries(&self.table.entries, ei), grad)
    }

    /// Composites a packet of rays through this block, one ray per lane, one sample per
    /// step: lane l takes its `ranges` of the ray `o + n·s` into `acc[accs[l]]`, for the
    /// first `accs.len()` lanes. Returns the samples taken (as the scalar caster counts
    /// them) and the pixels that stopped.
    #[inline(always)]
    pub(crate) fn cast_packet(
        &self,
        o: [f32x8; 3],
        s: [f32x8; 3],
        ranges: LaneRanges<f32x8>,
        accs: &[usize],
        acc: &mut [PixelAcc],
    ) -> (u64, usize) {
        let LaneRanges {
            owned,
            cast: (from, to),
        } = ranges;
        let one = f32x8::ONE;
        let stop = f32x8::splat(TERMINATE_BELOW);
        let lanes = <f32x8 as Lanes>::first(accs.len());
        let mut state = [[0f32; LANES]; 4];
        for (l, &a) in accs.iter().enumerate() {
            let p = acc[a];
            for ch in 0..3 {
                state[ch][l] = p.rgb[ch];
            }
            state[3][l] = p.t;
        }
        let mut rgb = [0, 1, 2].map(|ch| f32x8::from(state[ch]));
        let mut t = f32x8::from(state[3]);
        // VoxelRay::light in lanes.
        let light = self.shading.map(|sh| {
            let w = [0, 1, 2].map(|a| -s[a] * f32x8::splat(sh.spacing[a]));
            let len = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
                .sqrt()
                .max(f32x8::splat(f32::MIN_POSITIVE));
            w.map(|v| v / len)
        });
        let mut nf = from;
        let mut taken = f32x8::ZERO;
        let mut inrange = nf.cmp_lt(to) & lanes;
        let mut going = inrange & !t.cmp_lt(stop);
        // Software-pipelined: each step reads the next step's corners before it
        // composites its own, so the reads are in flight while the compositing waits.
        let front = |nf: f32x8, inrange: f32x8| {
            // o + n·s, separately rounded, as VoxelRay::at.
            let p = [0, 1, 2].map(|a| o[a] + nf * s[a]);
            let (fr, ia) = self.locate(&p);
            let occupied = self.occupied(&ia) & inrange;
            let c = if occupied.any() {
                self.corners(&ia)
            } else {
                [f32x8::ZERO; 8]
            };
            (fr, occupied, c)
        };
        let (mut fr, mut occupied, mut c) = front(nf, inrange);
        while going.any() {
            let next_nf = nf + one;
            let next_inrange = next_nf.cmp_lt(to) & lanes;
            let next = front(next_nf, next_inrange);
            if occupied.any() {
                let (e, grad) = self.entries(&c, &fr);
                let colour = match (self.shading, light) {
                    (Some(sh), Some(light)) => {
                        let (f, sp) = shade_lanes(sh, grad, light);
                        let hl = (one - e[0]) * sp;
                        [e[1] * f + hl, e[2] * f + hl, e[3] * f + hl]
                    }
                    _ => [e[1], e[2], e[3]],
                };
                let take = occupied & going;
                for ch in 0..3 {
                    rgb[ch] = take.blend(rgb[ch] + t * colour[ch], rgb[ch]);
                }
                t = take.blend(t * e[0], t);
            }
            taken = going.blend(taken + one, taken);
            nf = next_nf;
            inrange = next_inrange;
            (fr, occupied, c) = next;
            going = inrange & !t.cmp_lt(stop);
        }
        // Owned samples outside [from, to) count as taken: those before always, those after
        // if the ray is still going (as the scalar caster, which steps through them).
        let (n_lo, n_hi) = owned;
        let owns = n_lo.cmp_lt(n_hi) & lanes;
        let stopped = t.cmp_lt(stop) & lanes;
        let before = owns.blend(from - n_lo, f32x8::ZERO);
        let after = (owns & !stopped).blend(n_hi - to, f32x8::ZERO);
        let stopped = stopped.move_mask().count_ones() as usize;
        let (rgb, t) = (rgb.map(|v| v.to_array()), t.to_array());
        for (l, &a) in accs.iter().enumerate() {
            acc[a] = PixelAcc {
                rgb: [rgb[0][l], rgb[1][l], rgb[2][l]],
                t: t[l],
            };
        }
        // Sample numbers are exact integers in f32 (below 2^24), and so are their sums.
        ((taken + before + after).reduce_add() as u64, stopped)
    }
}

/// `Shading::light` in lanes: (colour factor, specular term).
#[inline(always)]
fn shade_lanes(sh: &Shading, g: [f32x8; 3], l: [f32x8; 3]) -> (f32x8, f32x8) {
    let n = [0, 1, 2].map(|a| g[a] * f32x8::splat(sh.inv_spacing[a]));
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let flat = len.cmp_lt(f32x8::splat(1e-12));
    let ndl = ((n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / len.max(f32x8::splat(1e-12)))
        .abs()
        .min(f32x8::ONE);
    let mut p = f32x8::ONE;
    for _ in 0..sh.power {
        p *= ndl;
    }
    let factor = flat.blend(
        f32x8::splat(sh.ambient + sh.diffuse),
        f32x8::splat(sh.ambient) + f32x8::splat(sh.diffuse) * ndl,
    );
    let spec = flat.blend(f32x8::ZERO, f32x8::splat(sh.specular) * p);
    (factor, spec)
}
