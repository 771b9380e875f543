//! The resolution pyramid: how many levels a volume has, their dims, where their voxels lie
//! in the world, and how one level's slices are halved into the next one's.
//!
//! Level 0 is the volume. Level l + 1 halves every axis of level l: its dims are
//! ⌈dₗ / 2⌉, and its voxel (i, j, k) is the mean of the 2×2×2 voxels (2i + {0,1}, 2j + {0,1},
//! 2k + {0,1}) of level l. On an odd edge the missing partner is the last voxel itself
//! (index clamped to dₗ − 1), so the last coarse voxel is the mean of the voxels that exist,
//! counted with multiplicity (one face voxel twice on one axis). Each level is computed from
//! the one above it, not from level 0.
//!
//! Integer means round to nearest, halves up: ⌊(Σ + 4) / 8⌋ (floor division, also for i16),
//! so every level stays inside the value range of the one above. f32 means are the f64 sum
//! divided by 8, rounded to f32.

use crate::dtype::Dtype;

/// Dims of `levels` levels of a volume of `dims`, level 0 first.
pub fn level_dims(dims: [u64; 3], levels: usize) -> Vec<[u64; 3]> {
    let mut out = Vec::with_capacity(levels);
    let mut d = dims;
    for _ in 0..levels {
        out.push(d);
        d = d.map(|x| x.div_ceil(2));
    }
    out
}

/// The number of levels `--levels auto` writes, level 0 included: halving stops at the first
/// level that fits in one brick of edge `brick` (so a volume that fits in one brick has 1).
pub fn auto_levels(dims: [u64; 3], brick: u32) -> usize {
    let b = brick.max(2) as u64;
    let mut d = dims;
    let mut n = 1;
    while d.iter().any(|&x| x > b) {
        d = d.map(|x| x.div_ceil(2));
        n += 1;
    }
    n
}

/// Where the voxels of one level lie in the world.
///
/// Voxel i of level l (per axis) sits at `origin + i·spacing`, with `spacing = 2^l·s₀` and
/// `origin = (2^l − 1)/2 · s₀`: the centre of the 2^l level-0 voxels it averages (level 1's
/// voxel i at (2i + ½)·s₀). Level 0 is origin 0, spacing s₀, as the contract says. Its
/// voxel centres span [origin, origin + (dₗ − 1)·spacing]; that box can start up to half a
/// coarse voxel inside level 0's and end up to half a coarse voxel beyond it (odd edges:
/// the last coarse voxel is nominally centred where the missing partner would be). A sampler
/// at a world position p reads level l at (p − origin) / spacing, clamped to [0, dₗ − 1]
/// per axis: the bricks' aprons repeat face voxels, exactly as at level 0's faces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// World position of voxel (0, 0, 0) of the level.
    pub origin: [f64; 3],
    /// World distance between the level's voxels along X, Y, Z.
    pub spacing: [f64; 3],
}

impl Placement {
    /// The placement of level `level` of a volume whose voxels are `spacing0` apart.
    pub fn of_level(level: usize, spacing0: [f64; 3]) -> Placement {
        let f = (1u64 << level.min(62)) as f64;
        Placement {
            origin: spacing0.map(|s| (f - 1.0) / 2.0 * s),
            spacing: spacing0.map(|s| f * s),
        }
    }

    /// The level's voxel coordinates of world position `p` (not clamped).
    pub fn to_voxel(&self, p: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|a| (p[a] - self.origin[a]) / self.spacing[a])
    }
}

/// Halves one level's slices into the next level's as they stream in, Z order.
pub struct Halver {
    dims: [u64; 3],
    dtype: Dtype,
    /// The next slice of this level to arrive.
    next_z: u64,
    /// An even slice waiting for its partner.
    carry: Option<Vec<u8>>,
}

impl Halver {
    /// A halver of a level of `dims` voxels of `dtype`.
    pub fn new(dims: [u64; 3], dtype: Dtype) -> Halver {
        Halver {
            dims,
            dtype,
            next_z: 0,
            carry: None,
        }
    }

    /// Takes the level's next whole slices; returns the next level's slices whose pairs are
    /// now complete (the last slice of an odd depth pairs with itself), if any.
    pub fn push(&mut self, data: &[u8]) -> Option<Vec<u8>> {
        use rayon::prelude::*;
        let (nx, ny) = (self.dims[0] as usize, self.dims[1] as usize);
        let sb = nx * ny * self.dtype.size();
        let slices: Vec<&[u8]> = data.chunks_exact(sb.max(1)).collect();
        let carry = self.carry.take();
        let mut pairs: Vec<(&[u8], &[u8])> = Vec::new();
        let mut held: Option<&[u8]> = carry.as_deref();
        for (i, &s) in slices.iter().enumerate() {
            let z = self.next_z + i as u64;
            if z % 2 == 1 {
                pairs.push((held.take().expect("an even slice precedes an odd one"), s));
            } else if z + 1 == self.dims[2] {
                pairs.push((s, s));
            } else {
                held = Some(s);
            }
        }
        self.next_z += slices.len() as u64;
        let half = nx.div_ceil(2) * ny.div_ceil(2) * self.dtype.size();
        let mut out = vec![0u8; pairs.len() * half];
        let dtype = self.dtype;
        out.par_chunks_mut(half.max(1))
            .zip(pairs.par_iter())
            .for_each(|(o, (a, b))| halve_pair(dtype, nx, ny, a, b, o));
        self.carry = held.map(<[u8]>::to_vec);
        (!out.is_empty()).then_some(out)
    }
}

/// Halves two consecutive XY slices `a` (z = 2k) and `b` (z = 2k + 1, or `a` again on an odd
/// edge) of a level whose slices are `nx`×`ny` voxels of `dtype` into one slice of the next
/// level (⌈nx/2⌉×⌈ny/2⌉), written to `out`.
pub fn halve_pair(dtype: Dtype, nx: usize, ny: usize, a: &[u8], b: &[u8], out: &mut [u8]) {
    match dtype {
        Dtype::U8 => halve_typed::<u8>(nx, ny, a, b, out),
        Dtype::U16 => halve_typed::<u16>(nx, ny, a, b, out),
        Dtype::I16 => halve_typed::<i16>(nx, ny, a, b, out),
        Dtype::F32 => halve_typed::<f32>(nx, ny, a, b, out),
    }
}

/// A voxel type the pyramid averages.
trait Voxel: Copy {
    const SIZE: usize;
    type Sum: Copy + std::ops::Add<Output = Self::Sum>;
    fn read(b: &[u8], i: usize) -> Self;
    fn widen(self) -> Self::Sum;
    fn mean8(s: Self::Sum) -> Self;
    fn write(self, b: &mut [u8], i: usize);
}

macro_rules! int_voxel {
    ($t:ty, $n:expr) => {
        impl Voxel for $t {
            const SIZE: usize = $n;
            type Sum = i32;
            #[inline]
            fn read(b: &[u8], i: usize) -> $t {
                <$t>::from_le_bytes(b[i * $n..(i + 1) * $n].try_into().unwrap())
            }
            #[inline]
            fn widen(self) -> i32 {
                self as i32
            }
            #[inline]
            fn mean8(s: i32) -> $t {
                // Within the type: the mean of 8 values of it, rounded, is one of its values.
                (s + 4).div_euclid(8) as $t
            }
            #[inline]
            fn write(self, b: &mut [u8], i: usize) {
                b[i * $n..(i + 1) * $n].copy_from_slice(&self.to_le_bytes());
            }
        }
    };
}
int_voxel!(u8, 1);
int_voxel!(u16, 2);
int_voxel!(i16, 2);

impl Voxel for f32 {
    const SIZE: usize = 4;
    type Sum = f64;
    #[inline]
    fn read(b: &[u8], i: usize) -> f32 {
        f32::from_le_bytes(b[i * 4..i * 4 + 4].try_into().unwrap())
    }
    #[inline]
    fn widen(self) -> f64 {
        self as f64
    }
    #[inline]
    fn mean8(s: f64) -> f32 {
        (s / 8.0) as f32
    }
    #[inline]
    fn write(self, b: &mut [u8], i: usize) {
        b[i * 4..i * 4 + 4].copy_from_slice(&self.to_le_bytes());
    }
}

fn halve_typed<T: Voxel>(nx: usize, ny: usize, a: &[u8], b: &[u8], out: &mut [u8]) {
    let (hx, hy) = (nx.div_ceil(2), ny.div_ceil(2));
    debug_assert_eq!(a.len(), nx * ny * T::SIZE);
    debug_assert_eq!(out.len(), hx * hy * T::SIZE);
    for j in 0..hy {
        let y0 = 2 * j;
        let y1 = (2 * j + 1).min(ny - 1);
        for i in 0..hx {
            let x0 = 2 * i;
            let x1 = (2 * i + 1).min(nx - 1);
            let mut s = T::read(a, y0 * nx + x0).widen();
            for (y, x, src) in [
                (y0, x1, a),
                (y1, x0, a),
                (y1, x1, a),
                (y0, x0, b),
                (y0, x1, b),
                (y1, x0, b),
                (y1, x1, b),
            ] {
                s = s + T::read(src, y * nx + x).widen();
            }
            T::mean8(s).write(out, j * hx + i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_levels_stop_at_one_brick() {
        assert_eq!(auto_levels([16, 16, 16], 16), 1);
        assert_eq!(auto_levels([17, 1, 1], 16), 2);
        assert_eq!(auto_levels([512, 512, 1728], 16), 8); // 1728 → 864 … 27 → 14
        assert_eq!(
            level_dims([5, 4, 1], 3),
            vec![[5, 4, 1], [3, 2, 1], [2, 1, 1]]
        );
    }

    #[test]
    fn halving_rounds_and_handles_odd_edges() {
        // 3×1 slices: x pairs (0,1) and (2,2); a and b differ by 1.
        let a: Vec<u8> = [10u16, 13, 7]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let b: Vec<u8> = [11u16, 14, 8]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let mut out = vec![0u8; 4];
        halve_pair(Dtype::U16, 3, 1, &a, &b, &mut out);
        // (10+13+10+13+11+14+11+14)/8 = 12.0; (7·4 + 8·4)/8 = 7.5 → 8 (halves up).
        assert_eq!(out, [12, 0, 8, 0]);
        let a: Vec<u8> = [-3i16, -4].iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut out = vec![0u8; 2];
        halve_pair(Dtype::I16, 2, 1, &a, &a, &mut out);
        // mean −3.5 rounds half up to −3.
        assert_eq!(i16::from_le_bytes([out[0], out[1]]), -3);
    }

    #[test]
    fn placement_centres_coarse_voxels_on_their_children() {
        let p = Placement::of_level(1, [1.0, 2.0, 0.5]);
        assert_eq!(p.origin, [0.5, 1.0, 0.25]);
        assert_eq!(p.spacing, [2.0, 4.0, 1.0]);
        // Level-1 voxel 3 on X averages level-0 voxels 6 and 7: centred at 6.5.
        assert_eq!(p.to_voxel([6.5, 1.0, 0.25]), [3.0, 0.0, 0.0]);
        let p2 = Placement::of_level(2, [1.0; 3]);
        assert_eq!(p2.origin, [1.5; 3]); // mean of level-0 voxels 0..4
        assert_eq!(Placement::of_level(0, [3.0; 3]).origin, [0.0; 3]);
    }
}
