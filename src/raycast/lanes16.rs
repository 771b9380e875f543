//! The SIMD caster's packet loop in 16 AVX-512 lanes, compiled where `avx512f` is enabled:
//! a packet of 16 rays through one brick, one ray per lane, one sample of every ray per step
//! (`lanes8.rs` has the same loop in 8 `wide` lanes, on every build). Each lane does the
//! scalar caster's operations in the scalar caster's order, so images are the scalar
//! caster's, bit for bit.
#![cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]

use super::packet::{LaneRanges, PacketLoop};
use crate::composite::{PixelAcc, TERMINATE_BELOW};
use crate::sampler::{trilinear, Sampler, VoxelData, MACRO_SHIFT};
use crate::shading::Shading;
use crate::simd::avx512::{bits, int, F};
use crate::tf::FrameTable;
use std::arch::x86_64::*;

impl PacketLoop for F {
    type Block<'a> = BlockLanes16<'a>;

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
    fn cast_packet(
        block: &BlockLanes16<'_>,
        o: [F; 3],
        s: [F; 3],
        ranges: LaneRanges<F>,
        accs: &[usize],
        acc: &mut [PixelAcc],
    ) -> (u64, usize) {
        block.cast_packet(o, s, ranges, accs, acc)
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
    pub(crate) fn new(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> BlockLanes16<'a> {
        // SAFETY: this module is compiled only with AVX-512F enabled.
        unsafe {
            let axis = table.axis;
            BlockLanes16 {
                block,
                table,
                shading,
                base: block.base.map(|v| _mm512_set1_ps(v)),
                scale: _mm512_set1_ps(block.scale),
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
    #[inline(always)]
    unsafe fn locate(&self, p: &[__m512; 3]) -> ([__m512; 3], [__m512i; 3]) {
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

    /// The lanes whose macro cell this frame's table can see.
    #[inline(always)]
    unsafe fn occupied(&self, ia: &[__m512i; 3]) -> __mmask16 {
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
                    let bit = _mm512_and_si512(_mm512_srlv_epi32(word, at), _mm512_set1_epi32(1));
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

    /// The 8 corners of every lane's cell, read in lanes `occupied` (0 in the others).
    #[inline(always)]
    unsafe fn corners(&self, ia: &[__m512i; 3], occupied: __mmask16) -> [F; 8] {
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
            VoxelData::Wide(d) => [0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1].map(|off| {
                F(_mm512_mask_i32gather_ps::<4>(
                    zero,
                    occupied,
                    at(off),
                    d.as_ptr(),
                ))
            }),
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

    /// The table entries (transmittance, r, g, b) of the samples with corners `c` and
    /// fractions `fr` in lanes `occupied` (1 in the others), and the gradient.
    #[inline(always)]
    unsafe fn entries(
        &self,
        c: &[F; 8],
        fr: &[__m512; 3],
        occupied: __mmask16,
    ) -> ([__m512; 4], [F; 3]) {
        let zero = _mm512_setzero_ps();
        let one = _mm512_set1_ps(1.0);
        let (value, grad) = trilinear(c, fr.map(F));
        // Nearest table entry, as FrameTable::index; clamped to [0, len − 1] first.
        let [tlo, tscale, tmax] = self.table_axis;
        let u = _mm512_min_ps(
            _mm512_max_ps(_mm512_mul_ps(_mm512_sub_ps(value.0, tlo), tscale), zero),
            tmax,
        );
        let ei = _mm512_cvttps_epi32(_mm512_add_ps(u, _mm512_set1_ps(0.5)));
        // Each entry is (t, r, g, b): two 64-bit gathers per 8 lanes fetch (t, r) and
        // (g, b), half the loads of four 32-bit gathers, then the pairs are unzipped.
        let ptr = self.table.entries.as_ptr() as *const f64;
        let halves = [
            _mm512_castsi512_si256(ei),
            _mm512_extracti64x4_epi64::<1>(ei),
        ];
        let masks = [occupied as u8, (occupied >> 8) as u8];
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
        let e = [
            _mm512_permutex2var_ps(tr[0], even, tr[1]),
            _mm512_permutex2var_ps(tr[0], odd, tr[1]),
            _mm512_permutex2var_ps(gb[0], even, gb[1]),
            _mm512_permutex2var_ps(gb[0], odd, gb[1]),
        ];
        (e, grad)
    }

    /// Composites a packet of rays through this block, one ray per lane, one sample per
    /// step: lane l takes its `ranges` of the ray `o + n·s` into `acc[accs[l]]`, for the
    /// first `accs.len()` lanes. Each lane does the scalar caster's operations in its
    /// order, so the result is the scalar caster's, bit for bit. Returns the samples taken
    /// (as the scalar caster counts them) and the pixels that stopped.
    #[inline(always)]
    pub(crate) fn cast_packet(
        &self,
        o: [F; 3],
        s: [F; 3],
        ranges: LaneRanges<F>,
        accs: &[usize],
        acc: &mut [PixelAcc],
    ) -> (u64, usize) {
        // SAFETY: this module is compiled only with AVX-512F enabled; every gather index is
        // clamped inside the block or the table (or masked off), and every accumulator
        // index is in `acc`.
        unsafe { self.cast_packet_unchecked(o, s, ranges, accs, acc) }
    }

    #[inline(always)]
    unsafe fn cast_packet_unchecked(
        &self,
        o: [F; 3],
        s: [F; 3],
        ranges: LaneRanges<F>,
        accs: &[usize],
        acc: &mut [PixelAcc],
    ) -> (u64, usize) {
        let LaneRanges {
            owned,
            cast: (from, to),
        } = ranges;
        let one = _mm512_set1_ps(1.0);
        let stop = _mm512_set1_ps(TERMINATE_BELOW);
        let lanes = ((1u32 << accs.len()) - 1) as __mmask16;
        let mut at = [0i32; 16];
        for (l, &a) in accs.iter().enumerate() {
            at[l] = (a * 4) as i32;
        }
        debug_assert!(accs.iter().all(|&a| a < acc.len()));
        let at = _mm512_loadu_si512(at.as_ptr() as *const _);
        let base = acc.as_mut_ptr() as *mut f32;
        let channel = |ch: i32| _mm512_add_epi32(at, _mm512_set1_epi32(ch));
        let load = |ch: i32| _mm512_mask_i32gather_ps::<4>(one, lanes, channel(ch), base);
        let mut rgb = [load(0), load(1), load(2)];
        let mut t = load(3);
        let light = self.shading.map(|sh| {
            // VoxelRay::light in lanes.
            let w = [0, 1, 2].map(|a| {
                // −s by its sign bit, as scalar negation (0 − s would turn −0 into +0).
                let neg = _mm512_xor_si512(int(s[a]), _mm512_set1_epi32(i32::MIN));
                _mm512_mul_ps(bits(neg), _mm512_set1_ps(sh.spacing[a]))
            });
            let len = _mm512_max_ps(
                _mm512_sqrt_ps(_mm512_add_ps(
                    _mm512_add_ps(_mm512_mul_ps(w[0], w[0]), _mm512_mul_ps(w[1], w[1])),
                    _mm512_mul_ps(w[2], w[2]),
                )),
                _mm512_set1_ps(f32::MIN_POSITIVE),
            );
            w.map(|v| _mm512_div_ps(v, len))
        });
        let (from, to) = (from.0, to.0);
        // The next step's reads depend only on the sample numbers, not on the compositing
        // (which waits on the gathers): so steps overlap. A lane that has stopped still
        // reads until its range ends, but composites nothing and counts nothing.
        let mut nf = from;
        let mut taken = _mm512_setzero_ps();
        let mut inrange = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(nf, to) & lanes;
        let mut going = inrange & !_mm512_cmp_ps_mask::<_CMP_LT_OQ>(t, stop);
        // Software-pipelined: each step reads the next step's corners before it
        // composites its own, so the reads are in flight while the compositing waits.
        let front = |nf: __m512, inrange: __mmask16| {
            // o + n·s, separately rounded, as VoxelRay::at.
            let p = [0, 1, 2].map(|a| _mm512_add_ps(o[a].0, _mm512_mul_ps(nf, s[a].0)));
            let (fr, ia) = self.locate(&p);
            let occupied = self.occupied(&ia) & inrange;
            let c = if occupied != 0 {
                self.corners(&ia, occupied)
            } else {
                [F(_mm512_setzero_ps()); 8]
            };
            (fr, occupied, c)
        };
        let (mut fr, mut occupied, mut c) = front(nf, inrange);
        while going != 0 {
            let next_nf = _mm512_add_ps(nf, one);
            let next_inrange = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(next_nf, to) & lanes;
            let next = front(next_nf, next_inrange);
            if occupied != 0 {
                let (e, grad) = self.entries(&c, &fr, occupied);
                let colour = match (self.shading, light) {
                    (Some(sh), Some(light)) => {
                        let (f, sp) = shade(sh, grad.map(|g| g.0), light);
                        let hl = _mm512_mul_ps(_mm512_sub_ps(one, e[0]), sp);
                        [1, 2, 3].map(|ch| _mm512_add_ps(_mm512_mul_ps(e[ch], f), hl))
                    }
                    _ => [e[1], e[2], e[3]],
                };
                let take = occupied & going;
                for ch in 0..3 {
                    let add = _mm512_mul_ps(t, colour[ch]);
                    rgb[ch] = _mm512_mask_add_ps(rgb[ch], take, rgb[ch], add);
                }
                t = _mm512_mask_mul_ps(t, take, t, e[0]);
            }
            taken = _mm512_mask_add_ps(taken, going, taken, one);
            nf = next_nf;
            inrange = next_inrange;
            (fr, occupied, c) = next;
            going = inrange & !_mm512_cmp_ps_mask::<_CMP_LT_OQ>(t, stop);
        }
        for (ch, v) in rgb.into_iter().chain([t]).enumerate() {
            _mm512_mask_i32scatter_ps::<4>(base, lanes, channel(ch as i32), v);
        }
        // Owned samples outside [from, to) count as taken: those before always, those after
        // if the ray is still going (as the scalar caster, which steps through them).
        let (n_lo, n_hi) = (owned.0 .0, owned.1 .0);
        let owns = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(n_lo, n_hi) & lanes;
        let stopped = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(t, stop) & lanes;
        let before = _mm512_maskz_sub_ps(owns, from, n_lo);
        let after = _mm512_maskz_sub_ps(owns & !stopped, n_hi, to);
        // Sample numbers are exact integers in f32 (below 2^24), and so are their sums.
        let count = _mm512_add_ps(taken, _mm512_add_ps(before, after));
        (
            _mm512_mask_reduce_add_ps(lanes, count) as u64,
            stopped.count_ones() as usize,
        )
    }
}

/// `Shading::light` in 16 lanes: (colour factor, specular term).
#[inline(always)]
unsafe fn shade(sh: &Shading, g: [__m512; 3], l: [__m512; 3]) -> (__m512, __m512) {
    let n = [0, 1, 2].map(|a| _mm512_mul_ps(g[a], _mm512_set1_ps(sh.inv_spacing[a])));
    let dot = |a: [__m512; 3], b: [__m512; 3]| {
        _mm512_add_ps(
            _mm512_add_ps(_mm512_mul_ps(a[0], b[0]), _mm512_mul_ps(a[1], b[1])),
            _mm512_mul_ps(a[2], b[2]),
        )
    };
    let len = _mm512_sqrt_ps(dot(n, n));
    let tiny = _mm512_set1_ps(1e-12);
    let flat = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(len, tiny);
    let ndl = _mm512_min_ps(
        _mm512_abs_ps(_mm512_div_ps(dot(n, l), _mm512_max_ps(len, tiny))),
        _mm512_set1_ps(1.0),
    );
    let mut p = _mm512_set1_ps(1.0);
    for _ in 0..sh.power {
        p = _mm512_mul_ps(p, ndl);
    }
    let lit = _mm512_add_ps(
        _mm512_set1_ps(sh.ambient),
        _mm512_mul_ps(_mm512_set1_ps(sh.diffuse), ndl),
    );
    let factor = _mm512_mask_blend_ps(flat, lit, _mm512_set1_ps(sh.ambient + sh.diffuse));
    let spec = _mm512_maskz_mov_ps(!flat, _mm512_mul_ps(_mm512_set1_ps(sh.specular), p));
    (factor, spec)
}
