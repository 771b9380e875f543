//! The SIMD caster's lane primitives in 16 AVX-512 lanes, compiled where `avx512f` is
//! enabled (`lanes8.rs` has them in 8 `wide` lanes): the per-block constants, `__mmask16`
//! masks, masked arithmetic, and the masked gathers of corners, table entries and
//! accumulators that the packet loop (`kernel.rs`, written once for both widths) is made of.
//!
//! Every function here is `#[inline(always)]` and runs inside [`cast_rect16`], the one
//! `#[target_feature(enable = "avx512f")]` entry, which the frame calls only where
//! `simd::has_avx512()` holds: that is the "AVX-512F is available" of the SAFETY comments.
#![cfg(target_arch = "x86_64")]

use super::kernel::PacketLoop;
use super::packet::{cast_rect, CastMask};
use crate::camera::PixelRect;
use crate::composite::PixelAcc;
use crate::frame::FrameContext;
use crate::sampler::{Sampler, VoxelData, MACRO_SHIFT};
use crate::shading::Shading;
use crate::simd::avx512::{bits, int, F};
use crate::stats::SampleCount;
use crate::tf::FrameTable;
use std::arch::x86_64::*;

/// The 16-lane `cast_rect` (`packet::cast_rect::<F>`), compiled for AVX-512F.
///
/// # Safety
///
/// The CPU must have AVX-512F (`simd::has_avx512()`).
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn cast_rect16(
    ctx: &FrameContext,
    acc: &mut [PixelAcc],
    tile: PixelRect,
    r: PixelRect,
    block: &Sampler,
    mask: &CastMask,
) -> (SampleCount, usize) {
    cast_rect::<F>(ctx, acc, tile, r, block, mask)
}

impl PacketLoop for F {
    type Block<'a> = BlockLanes16<'a>;
    type Mask = __mmask16;
    type Cell = [__m512i; 3];
    const READS_EVERY_LANE: bool = false;

    #[inline(always)]
    fn block<'a>(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> BlockLanes16<'a> {
        BlockLanes16::new(block, bits, table, shading)
    }
    #[inline(always)]
    fn shading<'b>(block: &'b BlockLanes16<'_>) -> Option<&'b Shading> {
        block.shading
    }
    #[inline(always)]
    fn lanes(n: usize) -> __mmask16 {
        debug_assert!(n <= 16);
        ((1u32 << n) - 1) as __mmask16
    }
    #[inline(always)]
    fn lt(a: F, b: F) -> __mmask16 {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a.0, b.0) }
    }
    #[inline(always)]
    fn any(m: __mmask16) -> bool {
        m != 0
    }
    #[inline(always)]
    fn count(m: __mmask16) -> usize {
        m.count_ones() as usize
    }
    #[inline(always)]
    fn select(m: __mmask16, t: F, f: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        F(unsafe { _mm512_mask_blend_ps(m, f.0, t.0) })
    }
    #[inline(always)]
    fn add_where(a: F, m: __mmask16, b: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        F(unsafe { _mm512_mask_add_ps(a.0, m, a.0, b.0) })
    }
    #[inline(always)]
    fn mul_where(a: F, m: __mmask16, b: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        F(unsafe { _mm512_mask_mul_ps(a.0, m, a.0, b.0) })
    }
    #[inline(always)]
    fn neg(v: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        F(unsafe { bits(_mm512_xor_si512(int(v), _mm512_set1_epi32(i32::MIN))) })
    }
    #[inline(always)]
    fn sqrt(v: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        F(unsafe { _mm512_sqrt_ps(v.0) })
    }
    #[inline(always)]
    fn abs(v: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        F(unsafe { _mm512_abs_ps(v.0) })
    }
    #[inline(always)]
    fn reduce_add(v: F) -> f32 {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        unsafe { _mm512_reduce_add_ps(v.0) }
    }
    #[inline(always)]
    fn load_acc(accs: &[usize], acc: &[PixelAcc]) -> [F; 4] {
        debug_assert!(accs.iter().all(|&a| a < acc.len()));
        let base = acc.as_ptr() as *const f32;
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        unsafe {
            let (at, lanes) = acc_index(accs);
            [0, 1, 2, 3].map(|ch| {
                F(_mm512_mask_i32gather_ps::<4>(
                    _mm512_set1_ps(1.0),
                    lanes,
                    _mm512_add_epi32(at, _mm512_set1_epi32(ch)),
                    base,
                ))
            })
        }
    }
    #[inline(always)]
    fn store_acc(v: [F; 4], accs: &[usize], acc: &mut [PixelAcc]) {
        debug_assert!(accs.iter().all(|&a| a < acc.len()));
        let base = acc.as_mut_ptr() as *mut f32;
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        unsafe {
            let (at, lanes) = acc_index(accs);
            for (ch, v) in v.into_iter().enumerate() {
                let idx = _mm512_add_epi32(at, _mm512_set1_epi32(ch as i32));
                _mm512_mask_i32scatter_ps::<4>(base, lanes, idx, v.0);
            }
        }
    }
    #[inline(always)]
    fn locate(block: &BlockLanes16<'_>, p: &[F; 3]) -> ([F; 3], [__m512i; 3]) {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        let (fr, ia) = unsafe { block.locate(&p.map(|v| v.0)) };
        (fr.map(F), ia)
    }
    #[inline(always)]
    fn occupied(block: &BlockLanes16<'_>, cell: &[__m512i; 3]) -> __mmask16 {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        unsafe { block.occupied(cell) }
    }
    #[inline(always)]
    fn macro_cell(block: &BlockLanes16<'_>, cell: &[__m512i; 3]) -> [F; 3] {
        // SAFETY: AVX-512F is available (the module's note); no memory is read.
        unsafe {
            let shift = _mm512_set1_epi32(MACRO_SHIFT);
            cell.map(|i| {
                F(_mm512_cvtepi32_ps(_mm512_srav_epi32(
                    _mm512_sub_epi32(i, block.apron),
                    shift,
                )))
            })
        }
    }
    #[inline(always)]
    fn eq_mask(a: F, b: F) -> __mmask16 {
        // SAFETY: AVX-512F is available (the module's note); no memory is read.
        unsafe { _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(a.0, b.0) }
    }
    #[inline(always)]
    fn corners(block: &BlockLanes16<'_>, cell: &[__m512i; 3], occupied: __mmask16) -> [F; 8] {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        unsafe { block.corners(cell, occupied) }
    }
    #[inline(always)]
    fn entries(block: &BlockLanes16<'_>, value: F, occupied: __mmask16) -> [F; 4] {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        unsafe { block.entries(value, occupied) }.map(F)
    }
    #[inline(always)]
    fn max_plain(a: F, b: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); no memory is read.
        F(unsafe { _mm512_max_ps(a.0, b.0) })
    }
    #[inline(always)]
    fn min_plain(a: F, b: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); no memory is read.
        F(unsafe { _mm512_min_ps(a.0, b.0) })
    }
    #[inline(always)]
    fn pow2(k: F) -> F {
        // SAFETY: AVX-512F is available (the module's note); no memory is read.
        unsafe {
            let e = _mm512_add_epi32(_mm512_cvttps_epi32(k.0), _mm512_set1_epi32(127));
            F(_mm512_castsi512_ps(_mm512_slli_epi32::<23>(e)))
        }
    }
    #[inline(always)]
    fn record_pair(records: &[[f32; 4]], e: F, m: __mmask16) -> [[F; 4]; 2] {
        // SAFETY: AVX-512F is available (the module's note); each pair index is clamped
        // into `records` here, so 2e and 2e + 1 are in it.
        unsafe {
            let top = _mm512_set1_ps((records.len() / 2 - 1) as f32);
            let e = _mm512_min_ps(_mm512_max_ps(e.0, _mm512_setzero_ps()), top);
            let i = _mm512_slli_epi32::<1>(_mm512_cvttps_epi32(e));
            let second = _mm512_add_epi32(i, _mm512_set1_epi32(1));
            [
                gather_quads(records, i, m).map(F),
                gather_quads(records, second, m).map(F),
            ]
        }
    }
    #[inline(always)]
    fn pair(
        block: &BlockLanes16<'_>,
        cell: &[__m512i; 3],
        d: [i32; 3],
        occupied: __mmask16,
    ) -> [F; 2] {
        // SAFETY: AVX-512F is available (the module's note); the accumulator indices `cast_rect`
        // passes are each in `acc`, other indices are clamped or masked off.
        unsafe { block.pair(cell, d, occupied) }
    }
}

/// Each lane's float offset of its accumulator in `acc` (as f32s), and the mask of the first
/// `accs.len()` lanes.
///
/// # Safety
///
/// AVX-512F is available; `accs` has at most 16 entries.
#[inline(always)]
unsafe fn acc_index(accs: &[usize]) -> (__m512i, __mmask16) {
    // SAFETY: AVX-512F is available (the module's note); every gather index is clamped
    // into the block or the table, or masked off (the comments at each).
    unsafe {
        let mut at = [0i32; 16];
        for (l, &a) in accs.iter().enumerate() {
            at[l] = (a * 4) as i32;
        }
        (
            _mm512_loadu_si512(at.as_ptr() as *const _),
            ((1u32 << accs.len()) - 1) as __mmask16,
        )
    }
}

/// What every ray through one block needs, splat once per block.
pub(crate) struct BlockLanes16<'a> {
    block: &'a Sampler<'a>,
    table: &'a FrameTable,
    shading: Option<&'a Shading>,
    base: [__m512; 3],
    scale: __m512,
    maxf: [__m512; 3],
    strides: [i32; 2],
    table_axis: [__m512; 3],
    apron: __m512i,
    cells_max: __m512i,
    cell_stride: [__m512i; 3],
    /// The macro-cell mask as two 32-bit words, where it fits in 64 bits.
    words: Option<[__m512i; 2]>,
}

impl<'a> BlockLanes16<'a> {
    /// The constants for `block`; `bits` is its macro-cell mask, where it fits in 64 bits.
    fn new(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> BlockLanes16<'a> {
        // The gathers read unchecked: their indices are clamped into `block.size` and the
        // table, which this makes sound.
        block.assert_layout();
        assert!(table.axis.len >= 1 && table.entries.len() >= table.axis.len);
        // SAFETY: AVX-512F is available (the module's note).
        unsafe {
            let axis = table.axis;
            BlockLanes16 {
                block,
                table,
                shading,
                base: block.place.base.map(|v| _mm512_set1_ps(v)),
                scale: _mm512_set1_ps(block.place.scale),
                maxf: block.size.map(|s| _mm512_set1_ps((s - 2) as f32)),
                strides: [block.size[0] as i32, (block.size[0] * block.size[1]) as i32],
                table_axis: [
                    _mm512_set1_ps(axis.lo),
                    _mm512_set1_ps(axis.scale),
                    _mm512_set1_ps((axis.len - 1) as f32),
                ],
                apron: _mm512_set1_epi32(block.apron()),
                cells_max: _mm512_set1_epi32(block.cells.max(1) as i32 - 1),
                cell_stride: [1, block.cells as i32, (block.cells * block.cells) as i32]
                    .map(|v| _mm512_set1_epi32(v)),
                words: bits.map(|b| {
                    [
                        _mm512_set1_epi32(b as u32 as i32),
                        _mm512_set1_epi32((b >> 32) as u32 as i32),
                    ]
                }),
            }
        }
    }

    /// Each lane's voxel cell (clamped so every corner is in the block) and its fractions.
    ///
    /// # Safety
    ///
    /// AVX-512F is available.
    #[inline(always)]
    unsafe fn locate(&self, p: &[__m512; 3]) -> ([__m512; 3], [__m512i; 3]) {
        // SAFETY: AVX-512F is available (the module's note); every gather index is clamped
        // into the block or the table, or masked off (the comments at each).
        unsafe {
            let zero = _mm512_setzero_ps();
            let zeroi = _mm512_setzero_si512();
            let mut fr = [zero; 3];
            let mut ia = [zeroi; 3];
            for ax in 0..3 {
                let l = _mm512_sub_ps(_mm512_mul_ps(p[ax], self.scale), self.base[ax]);
                let fl = _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(l);
                let fl = _mm512_min_ps(_mm512_max_ps(fl, zero), self.maxf[ax]);
                fr[ax] = _mm512_sub_ps(l, fl);
                ia[ax] = _mm512_cvttps_epi32(fl);
            }
            (fr, ia)
        }
    }

    /// The lanes whose macro cell this frame's table can see.
    ///
    /// # Safety
    ///
    /// AVX-512F is available.
    #[inline(always)]
    unsafe fn occupied(&self, ia: &[__m512i; 3]) -> __mmask16 {
        // SAFETY: AVX-512F is available (the module's note); every gather index is clamped
        // into the block or the table, or masked off (the comments at each).
        unsafe {
            let zeroi = _mm512_setzero_si512();
            if self.block.occupied.is_empty() {
                0xFFFF
            } else {
                // The macro cell of the voxels each sample reads (see Sampler::occupied_cell).
                let shift = _mm512_set1_epi32(MACRO_SHIFT);
                let cells = ia.map(|i| _mm512_srav_epi32(_mm512_sub_epi32(i, self.apron), shift));
                match self.words {
                    Some([lo, hi]) => {
                        // Bit x + 4y + 16z (`CastMask::bits`). A lane taking a sample reads voxels
                        // of its own brick, so its cell is in range unclamped (as the scalar
                        // caster's clamped one); other lanes' bits are masked off by the caller,
                        // and nothing is read from memory here.
                        let cell = _mm512_add_epi32(
                            cells[0],
                            _mm512_add_epi32(
                                _mm512_slli_epi32::<2>(cells[1]),
                                _mm512_slli_epi32::<4>(cells[2]),
                            ),
                        );
                        let low = _mm512_cmplt_epi32_mask(cell, _mm512_set1_epi32(32));
                        let word = _mm512_mask_blend_epi32(low, hi, lo);
                        let at = _mm512_and_si512(cell, _mm512_set1_epi32(31));
                        let bit =
                            _mm512_and_si512(_mm512_srlv_epi32(word, at), _mm512_set1_epi32(1));
                        _mm512_test_epi32_mask(bit, bit)
                    }
                    None => {
                        // Clamped: this gather reads memory for every lane.
                        let mut cell = zeroi;
                        for (c, stride) in cells.into_iter().zip(self.cell_stride) {
                            let c = _mm512_min_epi32(_mm512_max_epi32(c, zeroi), self.cells_max);
                            cell = _mm512_add_epi32(cell, _mm512_mullo_epi32(c, stride));
                        }
                        let g = _mm512_i32gather_epi32::<4>(cell, self.block.occupied.as_ptr());
                        _mm512_test_epi32_mask(g, g)
                    }
                }
            }
        }
    }

    /// The voxels at (x, y, z) and (x + 1, y, z) near every lane's cell
    /// (`PacketLoop::pair`), read in lanes `occupied` (0 in the others).
    ///
    /// # Safety
    ///
    /// AVX-512F is available.
    #[inline(always)]
    unsafe fn pair(&self, ia: &[__m512i; 3], d: [i32; 3], occupied: __mmask16) -> [F; 2] {
        // SAFETY: AVX-512F is available (the module's note); every gather index is clamped
        // into the block or the table, or masked off (the comments at each).
        unsafe {
            let zero = _mm512_setzero_ps();
            let zeroi = _mm512_setzero_si512();
            let s = self.block.size.map(|s| s as i32);
            let [sy, sz] = self.strides;
            let at = |a: usize, top: i32| {
                let v = _mm512_add_epi32(ia[a], _mm512_set1_epi32(d[a]));
                _mm512_min_epi32(_mm512_max_epi32(v, zeroi), _mm512_set1_epi32(top))
            };
            let idx = _mm512_add_epi32(
                at(0, s[0] - 2),
                _mm512_add_epi32(
                    _mm512_mullo_epi32(at(1, s[1] - 1), _mm512_set1_epi32(sy)),
                    _mm512_mullo_epi32(at(2, s[2] - 1), _mm512_set1_epi32(sz)),
                ),
            );
            match self.block.data {
                VoxelData::Wide(v) => [0, 1].map(|o| {
                    let i = _mm512_add_epi32(idx, _mm512_set1_epi32(o));
                    F(_mm512_mask_i32gather_ps::<4>(zero, occupied, i, v.as_ptr()))
                }),
                VoxelData::Narrow { values, offset } => {
                    // One 32-bit load per lane: the voxel and its X neighbour (x ≤ size − 2).
                    let ptr = values.as_ptr() as *const i32;
                    let w = _mm512_mask_i32gather_epi32::<2>(zeroi, occupied, idx, ptr);
                    let low = _mm512_set1_epi32(0xFFFF);
                    let off = _mm512_set1_ps(offset);
                    let x0 = _mm512_cvtepi32_ps(_mm512_and_si512(w, low));
                    let x1 = _mm512_cvtepi32_ps(_mm512_srli_epi32::<16>(w));
                    [F(_mm512_add_ps(x0, off)), F(_mm512_add_ps(x1, off))]
                }
            }
        }
    }

    /// The 8 corners of every lane's cell, read in lanes `occupied` (0 in the others).
    ///
    /// # Safety
    ///
    /// AVX-512F is available.
    #[inline(always)]
    unsafe fn corners(&self, ia: &[__m512i; 3], occupied: __mmask16) -> [F; 8] {
        // SAFETY: AVX-512F is available (the module's note); every gather index is clamped
        // into the block or the table, or masked off (the comments at each).
        unsafe {
            let zero = _mm512_setzero_ps();
            let zeroi = _mm512_setzero_si512();
            let [sy, sz] = self.strides;
            let idx = _mm512_add_epi32(
                ia[0],
                _mm512_add_epi32(
                    _mm512_mullo_epi32(ia[1], _mm512_set1_epi32(sy)),
                    _mm512_mullo_epi32(ia[2], _mm512_set1_epi32(sz)),
                ),
            );
            // Each axis index is clamped to [0, size − 2], so every corner is in the block.
            // Masked gathers: lanes that take no sample read nothing.
            let at = |off: i32| _mm512_add_epi32(idx, _mm512_set1_epi32(off));
            match self.block.data {
                VoxelData::Wide(d) => {
                    [0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1].map(|off| {
                        F(_mm512_mask_i32gather_ps::<4>(
                            zero,
                            occupied,
                            at(off),
                            d.as_ptr(),
                        ))
                    })
                }
                VoxelData::Narrow { values, offset } => {
                    // One 32-bit load per lane reads a voxel and its X neighbour (scale 2:
                    // the index counts u16s; x ≤ size − 2, so both are in the block).
                    let ptr = values.as_ptr() as *const i32;
                    let low = _mm512_set1_epi32(0xFFFF);
                    let off = _mm512_set1_ps(offset);
                    let mut c = [F(zero); 8];
                    for (k, o) in [0, sy, sz, sy + sz].into_iter().enumerate() {
                        let w = _mm512_mask_i32gather_epi32::<2>(zeroi, occupied, at(o), ptr);
                        let x0 = _mm512_cvtepi32_ps(_mm512_and_si512(w, low));
                        let x1 = _mm512_cvtepi32_ps(_mm512_srli_epi32::<16>(w));
                        // value = u16 + offset, as VoxelData::get.
                        c[2 * k] = F(_mm512_add_ps(x0, off));
                        c[2 * k + 1] = F(_mm512_add_ps(x1, off));
                    }
                    c
                }
            }
        }
    }

    /// The table entries (transmittance, r, g, b) nearest `value` in lanes `occupied` (1 in
    /// the others).
    ///
    /// # Safety
    ///
    /// AVX-512F is available.
    #[inline(always)]
    unsafe fn entries(&self, value: F, occupied: __mmask16) -> [__m512; 4] {
        // SAFETY: AVX-512F is available (the module's note); every gather index is clamped
        // into the block or the table, or masked off (the comments at each).
        unsafe {
            let zero = _mm512_setzero_ps();
            // Nearest table entry, as FrameTable::index; clamped to [0, len − 1] first.
            let [tlo, tscale, tmax] = self.table_axis;
            let u = _mm512_min_ps(
                _mm512_max_ps(_mm512_mul_ps(_mm512_sub_ps(value.0, tlo), tscale), zero),
                tmax,
            );
            let ei = _mm512_cvttps_epi32(_mm512_add_ps(u, _mm512_set1_ps(0.5)));
            // SAFETY: u is clamped to [0.5, len − 0.5] above, so ei is in the table.
            gather_quads(&self.table.entries, ei, occupied)
        }
    }
}

/// `quads[ei]` as four channels in lanes `m` (1 in the others): each entry (a, b, c, d) by
/// two 64-bit gathers per 8 lanes, (a, b) and (c, d), half the loads of four 32-bit
/// gathers, then the pairs unzipped.
///
/// # Safety
///
/// AVX-512F is available; every lane of `ei` in `m` is in `0..quads.len()`.
#[inline(always)]
unsafe fn gather_quads(quads: &[[f32; 4]], ei: __m512i, m: __mmask16) -> [__m512; 4] {
    // SAFETY: AVX-512F is available and the lanes read are in `quads` (this fn's contract).
    unsafe {
        let one = _mm512_set1_ps(1.0);
        let ptr = quads.as_ptr() as *const f64;
        let halves = [
            _mm512_castsi512_si256(ei),
            _mm512_extracti64x4_epi64::<1>(ei),
        ];
        let masks = [m as u8, (m >> 8) as u8];
        let pair = |h: usize, off: i32| {
            let q = _mm256_add_epi32(_mm256_slli_epi32::<1>(halves[h]), _mm256_set1_epi32(off));
            _mm512_castpd_ps(_mm512_mask_i32gather_pd::<8>(
                _mm512_castps_pd(one),
                masks[h],
                q,
                ptr,
            ))
        };
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
        let (tr, gb) = ([pair(0, 0), pair(1, 0)], [pair(0, 1), pair(1, 1)]);
        [
            _mm512_permutex2var_ps(tr[0], even, tr[1]),
            _mm512_permutex2var_ps(tr[0], odd, tr[1]),
            _mm512_permutex2var_ps(gb[0], even, gb[1]),
            _mm512_permutex2var_ps(gb[0], odd, gb[1]),
        ]
    }
}
