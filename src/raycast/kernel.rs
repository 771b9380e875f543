//! The SIMD caster's packet loop, written once for every width (Open VKL style: one kernel
//! source, each width supplying its lane primitives): a packet of rays through one brick,
//! one ray per lane, one sample of every ray per step. A width ([`PacketLoop`]) supplies its
//! registers' masks, its masked arithmetic and its gathers (`lanes8.rs`: 8 `wide` lanes on
//! every build; `lanes16.rs`: 16 AVX-512 lanes with masked gathers). Each lane does the
//! scalar caster's operations in the scalar caster's order, so images are the scalar
//! caster's, bit for bit.

use super::segment::{each4, segment, End};
use crate::composite::{PixelAcc, TERMINATE_BELOW};
use crate::gradient::{central, face_corners, GradientFilter, Stencil};
use crate::sampler::{trilinear, Sampler};
use crate::shading::Shading;
use crate::simd::Lanes;
use crate::stats::SampleCount;
use crate::tf::{FrameTable, SegmentTable};
use std::ops::{BitAnd, BitOr, Div, Not};

/// Each lane's samples through one block: those it owns, [owned.0, owned.1), and of
/// those the ones it steps through, [cast.0, cast.1) (the rest lie outside the block's
/// occupied cells, and are counted as skipped without being stepped). Pre-integrated, a
/// lane passes from its first sample straight to `resume` (the first in the box of occupied
/// cells) if that is further on; post-classified, `resume` is not used.
#[derive(Clone, Copy)]
pub(crate) struct LaneRanges<L> {
    pub(crate) owned: (L, L),
    pub(crate) cast: (L, L),
    pub(crate) resume: L,
}

/// A packet's rays as the packet loop takes them: lane l's ray `o + n·s` and its sample
/// ranges through the block.
#[derive(Clone, Copy)]
pub(crate) struct PacketRays<L> {
    pub(crate) o: [L; 3],
    pub(crate) s: [L; 3],
    pub(crate) ranges: LaneRanges<L>,
}

/// The block a packet is cast through, as the packet loop reads it: the block's constants
/// in the width's registers (its sampler, macro-cell mask and the frame's table), how a lane
/// leaves a transparent macro cell (`walk`, blocks that test cells) and the frame's segment
/// table (`pre`, pre-integrating frames).
pub(crate) struct PacketBlock<'p, 'b, L: PacketLoop> {
    pub(crate) block: &'p L::Block<'b>,
    pub(crate) walk: Option<&'p CellWalk<L>>,
    pub(crate) pre: Option<&'p SegmentTable>,
}

/// What a lane needs to leave a transparent macro cell in one step (`exit_cell`): the ray's
/// 1/s (the slab test's), and where the block's macro cells lie: stored coordinate q is at
/// position (q + `base`) / `scale`, and macro cell k of an axis starts at stored `apron` +
/// `MACRO`·k. Only for blocks that test cells.
#[derive(Clone, Copy)]
pub(crate) struct CellWalk<L> {
    pub(crate) inv: [L; 3],
    pub(crate) base: [L; 3],
    pub(crate) scale: L,
    pub(crate) apron: L,
}

/// One width's lane primitives for [`cast_packet`]: the per-block constants (splat once per
/// block), masks in the width's own form (a vector for `wide`, a `__mmask16` for AVX-512),
/// masked arithmetic, and the gathers of corners, table entries and accumulators. Every
/// arithmetic primitive is one separately rounded IEEE operation per lane (no FMA), as the
/// scalar caster's.
pub(crate) trait PacketLoop: Lanes + Div<Output = Self> {
    /// What every ray through one block needs, in this width's registers.
    type Block<'a>;
    /// A lane mask.
    type Mask: Copy
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;
    /// Each lane's voxel cell (integer lanes).
    type Cell: Copy;
    /// Whether [`corners`](Self::corners) and [`record_pair`](Self::record_pair) read every
    /// lane whatever their mask (then a lane's sample is known wherever any lane reads).
    const READS_EVERY_LANE: bool;

    /// The constants for `block`; `bits` is its macro-cell mask, where it fits in 64 bits.
    fn block<'a>(
        block: &'a Sampler<'a>,
        bits: Option<u64>,
        table: &'a FrameTable,
        shading: Option<&'a Shading>,
    ) -> Self::Block<'a>;
    /// The block's shading, if the frame shades.
    fn shading<'b>(block: &'b Self::Block<'_>) -> Option<&'b Shading>;

    /// The mask of the first `n` lanes.
    fn lanes(n: usize) -> Self::Mask;
    /// The mask of lanes where `a < b` (ordered).
    fn lt(a: Self, b: Self) -> Self::Mask;
    /// Whether any lane of `m` is set.
    fn any(m: Self::Mask) -> bool;
    /// How many lanes of `m` are set.
    fn count(m: Self::Mask) -> usize;
    /// `t` in the lanes of `m`, `f` in the others.
    fn select(m: Self::Mask, t: Self, f: Self) -> Self;
    /// `a + b` in the lanes of `m`, `a` in the others.
    fn add_where(a: Self, m: Self::Mask, b: Self) -> Self;
    /// `a · b` in the lanes of `m`, `a` in the others.
    fn mul_where(a: Self, m: Self::Mask, b: Self) -> Self;
    /// `−v` by its sign bit, as scalar negation (0 − v would turn −0 into +0).
    fn neg(v: Self) -> Self;
    /// Lane-wise square root (correctly rounded).
    fn sqrt(v: Self) -> Self;
    /// Lane-wise absolute value.
    fn abs(v: Self) -> Self;
    /// The sum of the lanes (exact here: callers sum integers below 2^24).
    fn reduce_add(v: Self) -> f32;

    /// `acc[accs[l]]` as (r, g, b, t) in lane l, for the first `accs.len()` lanes (1 in
    /// the others).
    fn load_acc(accs: &[usize], acc: &[PixelAcc]) -> [Self; 4];
    /// Writes lane l of (r, g, b, t) to `acc[accs[l]]`, for the first `accs.len()` lanes.
    fn store_acc(v: [Self; 4], accs: &[usize], acc: &mut [PixelAcc]);

    /// Each lane's voxel cell of the point `p` (clamped so every corner is in the block)
    /// and its fractions.
    fn locate(block: &Self::Block<'_>, p: &[Self; 3]) -> ([Self; 3], Self::Cell);
    /// The lanes whose macro cell this frame's table can see.
    fn occupied(block: &Self::Block<'_>, cell: &Self::Cell) -> Self::Mask;
    /// Each lane's macro cell on each axis, (cell − apron) >> `MACRO_SHIFT` unclamped, as
    /// floats: what `occupied` tests is a function of these three.
    fn macro_cell(block: &Self::Block<'_>, cell: &Self::Cell) -> [Self; 3];
    /// The mask of lanes where `a == b`.
    fn eq_mask(a: Self, b: Self) -> Self::Mask;
    /// The 8 corners of every lane's cell, read at least in the lanes of `occupied`.
    fn corners(block: &Self::Block<'_>, cell: &Self::Cell, occupied: Self::Mask) -> [Self; 8];
    /// The table entries (transmittance, r, g, b) nearest `value` (as
    /// `FrameTable::index`), read at least in the lanes of `occupied`.
    fn entries(block: &Self::Block<'_>, value: Self, occupied: Self::Mask) -> [Self; 4];
    /// 2^k in every lane, for integer `k` (as a float) in [−126, 0]: exact, from the bits.
    fn pow2(k: Self) -> Self;
    /// `a` where `a > b`, else `b`: the bare max instruction, one operation (no NaN test,
    /// which `Lanes::max` pays for; the segment routine's inputs are never NaN).
    fn max_plain(a: Self, b: Self) -> Self;
    /// `a` where `a < b`, else `b` (as `max_plain`).
    fn min_plain(a: Self, b: Self) -> Self;
    /// `records[2e]` and `records[2e + 1]` as 4 channels each in every lane, `e` an integer
    /// as a float, read at least in the lanes of `m` (indices clamped into `records`): the
    /// two records of a segment table entry, adjacent in memory, in one read.
    fn record_pair(records: &[[f32; 4]], e: Self, m: Self::Mask) -> [[Self; 4]; 2];
    /// The voxels at stored (x, y, z) and (x + 1, y, z) of every lane, where x is the
    /// lane's cell x + `d[0]` clamped to [0, size − 2], y and z its cell's + `d[1]`, `d[2]`
    /// clamped to [0, size − 1]: the reads of the central-difference stencil
    /// ([`stencil`]). Read at least in the lanes of `occupied`.
    fn pair(
        block: &Self::Block<'_>,
        cell: &Self::Cell,
        d: [i32; 3],
        occupied: Self::Mask,
    ) -> [Self; 2];
}

/// The central-difference stencil of every lane's cell (`gradient::Stencil`, each
/// coordinate clamped to the block as `gradient::stencil_in`), from [`PacketLoop::pair`]:
/// along y and z a pair holds both face corners' voxels; along x one of each pair is used.
#[inline(always)]
fn stencil<L: PacketLoop>(block: &L::Block<'_>, cell: &L::Cell, occupied: L::Mask) -> Stencil<L> {
    let mut lo = [[L::splat(0.0); 4]; 3];
    let mut hi = lo;
    for (j, k) in face_corners(0).into_iter().enumerate() {
        let (dy, dz) = (((k >> 1) & 1) as i32, ((k >> 2) & 1) as i32);
        // x − 1 (clamped at 0) is the first of the pair there; x + 2 (clamped at size − 1)
        // the second of the pair at x + 1 (clamped at size − 2).
        lo[0][j] = L::pair(block, cell, [-1, dy, dz], occupied)[0];
        hi[0][j] = L::pair(block, cell, [1, dy, dz], occupied)[1];
    }
    for e in 0..2 {
        // Face corners of y: k = 0, 1, 4, 5 (x = 0, 1 at z = e); of z: k = 0, 1, 2, 3.
        [lo[1][2 * e], lo[1][2 * e + 1]] = L::pair(block, cell, [0, -1, e as i32], occupied);
        [hi[1][2 * e], hi[1][2 * e + 1]] = L::pair(block, cell, [0, 2, e as i32], occupied);
        [lo[2][2 * e], lo[2][2 * e + 1]] = L::pair(block, cell, [0, e as i32, -1], occupied);
        [hi[2][2 * e], hi[2][2 * e + 1]] = L::pair(block, cell, [0, e as i32, 2], occupied);
    }
    Stencil { lo, hi }
}

/// Composites a packet of rays through one block, one ray per lane, one sample per step:
/// lane l takes its `ranges` of the ray `o + n·s` (`rays`) into `acc[accs[l]]`, for the
/// first `accs.len()` lanes. Each lane does the scalar caster's operations in its order, so the
/// result is the scalar caster's, bit for bit. With `walk` (a block that tests cells), a
/// lane in a transparent macro cell leaves the cell in one step: the samples it passes are
/// no-ops (transmittance 1, no colour) that the scalar caster also reads nothing for.
/// Returns the samples taken and skipped (as the scalar caster counts them) and the pixels
/// that stopped.
///
/// With `pre` (a pre-integrating frame), each sample taken draws the segment from the
/// sample before it, as the scalar caster (`scalar::cast_scalar_pre`, whose note says what
/// is read and why passing the rest is exact).
#[inline(always)]
pub(crate) fn cast_packet<L: PacketLoop>(
    on: &PacketBlock<'_, '_, L>,
    rays: PacketRays<L>,
    accs: &[usize],
    acc: &mut [PixelAcc],
) -> (SampleCount, usize) {
    match on.pre {
        None => cast_packet_as::<L, false>(on, rays, accs, acc),
        Some(_) => cast_packet_as::<L, true>(on, rays, accs, acc),
    }
}

/// [`cast_packet`], post-classified or (`PRE`) pre-integrated through `pre`: one loop, the
/// choice made at compile time, so the post loop is what it was.
#[inline(always)]
fn cast_packet_as<L: PacketLoop, const PRE: bool>(
    on: &PacketBlock<'_, '_, L>,
    rays: PacketRays<L>,
    accs: &[usize],
    acc: &mut [PixelAcc],
) -> (SampleCount, usize) {
    let PacketBlock { block, walk, pre } = *on;
    let PacketRays { o, s, ranges } = rays;
    let LaneRanges {
        owned,
        cast: (from, to),
        resume,
    } = ranges;
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let stop = L::splat(TERMINATE_BELOW);
    let lanes = L::lanes(accs.len());
    let [r, g, b, mut t] = L::load_acc(accs, acc);
    let mut rgb = [r, g, b];
    let shading = L::shading(block);
    // VoxelRay::light in lanes.
    let light = shading.map(|sh| {
        let w = [0, 1, 2].map(|a| L::neg(s[a]) * L::splat(sh.spacing[a]));
        let len = L::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).max(L::splat(f32::MIN_POSITIVE));
        w.map(|v| v / len)
    });
    // The next step's reads depend only on the sample numbers, not on the compositing
    // (which waits on the gathers): so steps overlap. A lane that has stopped still reads
    // until its range ends, but composites nothing and counts nothing.
    let mut nf = from;
    // Samples read while going, and each lane's last one (where a lane that stops stopped).
    let mut taken = zero;
    let mut last = zero;
    let mut inrange = L::lt(nf, to) & lanes;
    let mut going = inrange & !L::lt(t, stop);
    // Each step reads the next step's corners after it composites its own: the core
    // overlaps them all the same (they do not depend on the compositing), and only one
    // step's corners are live at a time (read before, both steps' were, and with AVX2's 16
    // registers most of them were spilled every step: measured, 6% more instructions).
    // `occupied`: the lanes that read this step's sample; with `PRE`, those whose cell can
    // attenuate (`cells`) or whose last step's could (`force`), see `scalar::cast_scalar_pre`.
    let front = |nf: L, inrange: L::Mask, force: L::Mask| {
        // o + n·s, separately rounded, as VoxelRay::at.
        let p = [0, 1, 2].map(|a| o[a] + nf * s[a]);
        let (fr, cell) = L::locate(block, &p);
        let cells = L::occupied(block, &cell) & inrange;
        let occupied = if PRE {
            (cells | force) & inrange
        } else {
            cells
        };
        let c = if L::any(occupied) {
            L::corners(block, &cell, occupied)
        } else {
            [zero; 8]
        };
        (fr, occupied, c, cell, cells)
    };
    let none = !lanes & lanes;
    // With `PRE`: every lane reads its first sample; the front end of each lane's next
    // segment and its sample number (−2: none yet).
    let (mut fr, mut occupied, mut c, mut cell, mut cells) =
        front(nf, inrange, if PRE { lanes } else { none });
    let mut front_end: Option<End<L>> = None;
    let mut front_n = L::splat(-2.0);
    let wide_filter = shading.is_some_and(|sh| sh.filter == GradientFilter::Central);
    while L::any(going) {
        // A step where no lane reads (every lane in a transparent cell): each lane leaves
        // its cell in one step. Only then: measured, exits taken in steps where some lanes
        // read cost more than they save (the next step's reads wait on the exit).
        let next_nf = match walk {
            Some(w) if !L::any(occupied) => exit_cell::<L>(block, w, &rays, nf, &cell, going),
            _ => nf + one,
        };
        // Pre-integrated, the samples before `resume` after the first are transparent
        // segments (`LaneRanges`): past it, this is nf + 1 or the exit, unchanged.
        let next_nf = if PRE {
            L::max_plain(next_nf, resume)
        } else {
            next_nf
        };
        let next_inrange = L::lt(next_nf, to) & lanes;
        if L::any(occupied) {
            // The same trilinear as the scalar caster, in lanes (the gradient is dropped
            // by the compiler when not shading).
            let (value, grad) = trilinear(&c, fr);
            let e = match pre {
                Some(table) if PRE => {
                    let record = |m: L::Mask| move |e: L| L::record_pair(&table.records, e, m);
                    let back = End::at(table, value, record(occupied));
                    // Lanes whose sample before was not read: read it now, from this block.
                    let before = nf - one;
                    let stale = occupied & going & !L::eq_mask(front_n, before);
                    let mut from = front_end.unwrap_or(back);
                    if L::any(stale) {
                        let p = [0, 1, 2].map(|a| o[a] + before * s[a]);
                        let (ffr, fcell) = L::locate(block, &p);
                        // As `scalar::value_at`: the nearest point of the stored voxels.
                        let ffr = ffr.map(|x| x.max(zero).min(one));
                        let fc = L::corners(block, &fcell, stale);
                        let fresh = End::at(table, trilinear(&fc, ffr).0, record(stale));
                        from = select_end::<L>(stale, &fresh, &from);
                    }
                    // Where the gathers read every lane, every lane in range has its
                    // sample at nf: the next segment's front, so a lane entering an
                    // attenuating cell next step need not read it again (an owned sample's
                    // fractions are in [0, 1), so it is what that read would give). Lanes
                    // out of range never read again, so they may take it too.
                    if L::READS_EVERY_LANE {
                        front_end = Some(back);
                        front_n = nf;
                    } else {
                        front_end = Some(select_end::<L>(occupied, &back, &from));
                        front_n = L::select(occupied, nf, front_n);
                    }
                    segment(&from, &back)
                }
                _ => L::entries(block, value, occupied),
            };
            let colour = match (shading, light) {
                (Some(sh), Some(light)) => {
                    // The wider filter's reads only where a sample shows (a transparent
                    // one adds exactly nothing, whatever its gradient).
                    let grad = if wide_filter && L::any(occupied & going & L::lt(e[0], one)) {
                        central(&c, &stencil::<L>(block, &cell, occupied), fr)
                    } else {
                        grad
                    };
                    let (f, sp) = shade::<L>(sh, grad, light);
                    let hl = (one - e[0]) * sp;
                    [e[1] * f + hl, e[2] * f + hl, e[3] * f + hl]
                }
                _ => [e[1], e[2], e[3]],
            };
            let take = occupied & going;
            for ch in 0..3 {
                rgb[ch] = L::add_where(rgb[ch], take, t * colour[ch]);
            }
            t = L::mul_where(t, take, e[0]);
            // Counted here, not per step: measured, a count per step cost ~5%.
            taken = L::add_where(taken, take, one);
            last = L::select(take, nf, last);
        }
        // A jump is taken only where no lane reads, so no cell before it can attenuate.
        let next = front(next_nf, next_inrange, if PRE { cells } else { none });
        nf = next_nf;
        inrange = next_inrange;
        (fr, occupied, c, cell, cells) = next;
        going = inrange & !L::lt(t, stop);
    }
    L::store_acc([rgb[0], rgb[1], rgb[2], t], accs, acc);
    // The samples a lane passed while going: all it owns if it is still going (as the
    // scalar caster, which steps through them), else those up to the one it stopped at (a
    // sample it took: only those attenuate). Those not taken were skipped.
    let (n_lo, n_hi) = owned;
    let owns = L::lt(n_lo, n_hi) & lanes;
    let stopped = L::lt(t, stop) & lanes;
    let going_on = L::select(owns, n_hi - n_lo, zero);
    let passed = L::select(stopped & L::lt(from, to), last + one - n_lo, going_on);
    // Sample numbers are exact integers in f32 (below 2^24), and so are their sums.
    let taken = L::reduce_add(taken) as u64;
    let passed = L::reduce_add(passed) as u64;
    let count = SampleCount {
        taken,
        skipped: passed - taken,
    };
    (count, L::count(stopped))
}

/// `a` in the lanes of `m`, `b` in the others, for every part of a segment's end.
#[inline(always)]
fn select_end<L: PacketLoop>(m: L::Mask, a: &End<L>, b: &End<L>) -> End<L> {
    End {
        u: L::select(m, a.u, b.u),
        cum: each4(|c| L::select(m, a.cum[c], b.cum[c])),
        cell: each4(|c| L::select(m, a.cell[c], b.cell[c])),
    }
}

/// The next sample of each lane of `lanes` (in a transparent macro cell at sample `nf`,
/// voxel cell `cell`) along its ray `o + n·s` of `rays`: the first that may lie in another
/// macro cell (or `to`, the end of the lane's cast range), or nf + 1.
/// The exit comes from the slab test of the cell's box; it is then checked exactly: the
/// sample before it must lie in the same macro cell, computed as every sample's is. Every
/// coordinate of o + n·s is monotone in n, and so is each axis' macro cell, so then every
/// sample between lies in that cell too: all transparent, none skipped that adds anything.
/// Other lanes go to nf + 1.
#[inline(always)]
fn exit_cell<L: PacketLoop>(
    block: &L::Block<'_>,
    w: &CellWalk<L>,
    rays: &PacketRays<L>,
    nf: L,
    cell: &L::Cell,
    lanes: L::Mask,
) -> L {
    let PacketRays { o, s, ranges } = *rays;
    let to = ranges.cast.1;
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let step = nf + one;
    let mc = L::macro_cell(block, cell);
    let side = L::splat(pofvol_bricks::MACRO as f32);
    let mut t = L::splat(f32::MAX);
    for a in 0..3 {
        // The face the ray leaves the cell by: the far one on the axis it moves along.
        let ahead = L::select(L::lt(zero, s[a]), one, zero);
        let q = w.apron + side * (mc[a] + ahead);
        let ta = ((q + w.base[a]) / w.scale - o[a]) * w.inv[a];
        t = L::select(L::eq_mask(s[a], zero), t, t.min(ta));
    }
    let k = t.ceil().min(to).max(step);
    let last = k - one;
    let (_, c) = L::locate(block, &[0, 1, 2].map(|a| o[a] + last * s[a]));
    let mc_last = L::macro_cell(block, &c);
    let same = L::eq_mask(mc[0], mc_last[0])
        & L::eq_mask(mc[1], mc_last[1])
        & L::eq_mask(mc[2], mc_last[2]);
    L::select(same & lanes, k, step)
}

/// `Shading::light` in lanes: (colour factor, specular term).
#[inline(always)]
fn shade<L: PacketLoop>(sh: &Shading, g: [L; 3], l: [L; 3]) -> (L, L) {
    let n = [0, 1, 2].map(|a| g[a] * L::splat(sh.inv_spacing[a]));
    let dot = |a: [L; 3], b: [L; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let len = L::sqrt(dot(n, n));
    let tiny = L::splat(1e-12);
    let flat = L::lt(len, tiny);
    let ndl = L::abs(dot(n, l) / len.max(tiny)).min(L::splat(1.0));
    let mut p = L::splat(1.0);
    for _ in 0..sh.power {
        p = p * ndl;
    }
    let lit = L::splat(sh.ambient) + L::splat(sh.diffuse) * ndl;
    let factor = L::select(flat, L::splat(sh.ambient + sh.diffuse), lit);
    let spec = L::select(flat, L::splat(0.0), L::splat(sh.specular) * p);
    (factor, spec)
}
