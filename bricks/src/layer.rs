//! The slices of one level that the converter holds, and the bricks cut out of them.
//!
//! Slices arrive in Z order in chunks of a few; a brick layer is cut once every slice its
//! bricks and aprons need has arrived, and chunks no later layer needs are dropped. So a
//! level holds about one brick layer of slices plus what the reader has sent ahead.

use crate::dtype::Dtype;
use crate::grid::BrickGrid;
use std::collections::VecDeque;

/// Consecutive XY slices of one level: chunks of whole slices, each with its first Z.
pub(crate) struct SliceWindow {
    slice_bytes: usize,
    chunks: VecDeque<(u64, Vec<u8>)>,
    /// One past the last slice received.
    end: u64,
}

impl SliceWindow {
    /// An empty window of slices of `slice_bytes` bytes.
    pub fn new(slice_bytes: usize) -> SliceWindow {
        SliceWindow {
            slice_bytes,
            chunks: VecDeque::new(),
            end: 0,
        }
    }

    /// One past the last slice received.
    pub fn end(&self) -> u64 {
        self.end
    }

    /// Appends the slices in `data` (whole slices, continuing at `end()`).
    pub fn push(&mut self, data: Vec<u8>) {
        debug_assert_eq!(data.len() % self.slice_bytes.max(1), 0);
        let n = (data.len() / self.slice_bytes.max(1)) as u64;
        if n > 0 {
            self.chunks.push_back((self.end, data));
            self.end += n;
        }
    }

    /// Slice `z`, which must be held.
    pub fn slice(&self, z: u64) -> &[u8] {
        let i = self.chunks.partition_point(|(z0, _)| *z0 <= z) - 1;
        let (z0, data) = &self.chunks[i];
        let s = (z - z0) as usize * self.slice_bytes;
        &data[s..s + self.slice_bytes]
    }

    /// Drops the chunks whose slices all lie below `z`, handing their buffers to `recycle`.
    pub fn drop_below(&mut self, z: u64, recycle: &mut impl FnMut(Vec<u8>)) {
        while let Some((z0, data)) = self.chunks.front() {
            let n = (data.len() / self.slice_bytes.max(1)) as u64;
            if z0 + n > z {
                break;
            }
            let (_, data) = self.chunks.pop_front().expect("front exists");
            recycle(data);
        }
    }
}

/// One brick layer of a level, ready to be cut: its window holds every slice it needs.
pub(crate) struct LayerView<'a> {
    pub window: &'a SliceWindow,
    pub grid: &'a BrickGrid,
    pub dtype: Dtype,
}

impl LayerView<'_> {
    /// Copies brick `c` with its apron into `out` (X fastest); voxels beyond the volume
    /// repeat the nearest face voxel.
    pub fn extract(&self, c: [u32; 3], out: &mut Vec<u8>) {
        let g = self.grid;
        let p = g.padded();
        let s = self.dtype.size();
        let o = g.origin(c);
        let a = g.apron as i64;
        let clamp = |v: i64, n: u64| v.clamp(0, n as i64 - 1) as u64;
        let xs: Vec<usize> = (0..p)
            .map(|l| clamp(o[0] as i64 - a + l as i64, g.dims[0]) as usize)
            .collect();
        let contiguous = xs.windows(2).all(|w| w[1] == w[0] + 1);
        out.clear();
        out.reserve(p * p * p * s);
        let row = g.dims[0] as usize * s;
        for lz in 0..p {
            let slice = self
                .window
                .slice(clamp(o[2] as i64 - a + lz as i64, g.dims[2]));
            for ly in 0..p {
                let y = clamp(o[1] as i64 - a + ly as i64, g.dims[1]) as usize;
                let r = &slice[y * row..(y + 1) * row];
                if contiguous {
                    out.extend_from_slice(&r[xs[0] * s..(xs[0] + p) * s]);
                } else {
                    for &x in &xs {
                        out.extend_from_slice(&r[x * s..(x + 1) * s]);
                    }
                }
            }
        }
    }
}

/// The smallest and largest value of a buffer of little-endian voxels.
pub(crate) fn value_range(dtype: Dtype, raw: &[u8]) -> (f32, f32) {
    fn fold<const N: usize, T: PartialOrd + Copy>(
        raw: &[u8],
        read: impl Fn([u8; N]) -> T,
        init: (T, T),
    ) -> (T, T) {
        raw.chunks_exact(N).fold(init, |(a, b), c| {
            let v = read(c.try_into().unwrap());
            (if v < a { v } else { a }, if v > b { v } else { b })
        })
    }
    match dtype {
        Dtype::U8 => {
            let (a, b) = fold::<1, u8>(raw, |c| c[0], (u8::MAX, 0));
            (a as f32, b as f32)
        }
        Dtype::U16 => {
            let (a, b) = fold::<2, u16>(raw, u16::from_le_bytes, (u16::MAX, 0));
            (a as f32, b as f32)
        }
        Dtype::I16 => {
            let (a, b) = fold::<2, i16>(raw, i16::from_le_bytes, (i16::MAX, i16::MIN));
            (a as f32, b as f32)
        }
        Dtype::F32 => fold::<4, f32>(raw, f32::from_le_bytes, (f32::INFINITY, f32::NEG_INFINITY)),
    }
}
