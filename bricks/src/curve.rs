//! Space-filling curves over the brick grid: Hilbert (the store's layout and the default
//! worker assignment) and Z (Morton), which the paper compares it with.

/// Which curve orders the bricks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Curve {
    /// 3D Hilbert curve (default): consecutive bricks are always face neighbours.
    #[default]
    Hilbert,
    /// Z-order (Morton): bit interleaving; cheaper, with jumps between octants.
    Z,
}

impl std::str::FromStr for Curve {
    type Err = String;
    fn from_str(s: &str) -> Result<Curve, String> {
        match s {
            "hilbert" => Ok(Curve::Hilbert),
            "z" | "morton" => Ok(Curve::Z),
            _ => Err(format!("unknown curve '{s}' (expected hilbert or z)")),
        }
    }
}

impl Curve {
    /// The curve's index of cell (x, y, z) in a cube of side 2^bits.
    pub fn index(self, p: [u32; 3], bits: u32) -> u64 {
        match self {
            Curve::Hilbert => hilbert_index(p, bits),
            Curve::Z => morton_index(p, bits),
        }
    }

    /// Cells of a grid of `counts` in curve order: `order[rank] = linear id`
    /// (linear id = x + nx·(y + ny·z)).
    pub fn order(self, counts: [u32; 3]) -> Vec<u32> {
        let side = counts.iter().copied().max().unwrap_or(1).max(1);
        let bits = 32 - (side - 1).leading_zeros();
        let n = counts[0] as usize * counts[1] as usize * counts[2] as usize;
        let mut keyed: Vec<(u64, u32)> = Vec::with_capacity(n);
        for z in 0..counts[2] {
            for y in 0..counts[1] {
                for x in 0..counts[0] {
                    let id = x + counts[0] * (y + counts[1] * z);
                    keyed.push((self.index([x, y, z], bits), id));
                }
            }
        }
        keyed.sort_unstable();
        keyed.into_iter().map(|(_, id)| id).collect()
    }

    /// Cells of one `nx`×`ny` layer of a grid in the 2D curve's order: `order[rank] = x +
    /// nx·y`. The store lays each brick layer's payloads out along it.
    pub fn order_layer(self, nx: u32, ny: u32) -> Vec<u32> {
        let side = nx.max(ny).max(1);
        let bits = 32 - (side - 1).leading_zeros();
        let mut keyed: Vec<(u64, u32)> = (0..ny)
            .flat_map(|y| (0..nx).map(move |x| (x, y)))
            .map(|(x, y)| {
                let key = match self {
                    Curve::Hilbert => hilbert_index_2d(x, y, bits),
                    Curve::Z => morton_index([x, y, 0], bits),
                };
                (key, x + nx * y)
            })
            .collect();
        keyed.sort_unstable();
        keyed.into_iter().map(|(_, id)| id).collect()
    }

    /// `rank[x + nx·y]` = position of that cell of a layer along the 2D curve (the inverse
    /// of `order_layer`).
    pub fn ranks_layer(self, nx: u32, ny: u32) -> Vec<u32> {
        let order = self.order_layer(nx, ny);
        let mut rank = vec![0u32; order.len()];
        for (r, &id) in order.iter().enumerate() {
            rank[id as usize] = r as u32;
        }
        rank
    }

    /// `rank[id]` = position of cell `id` along the curve (the inverse of `order`).
    pub fn ranks(self, counts: [u32; 3]) -> Vec<u32> {
        let order = self.order(counts);
        let mut rank = vec![0u32; order.len()];
        for (r, &id) in order.iter().enumerate() {
            rank[id as usize] = r as u32;
        }
        rank
    }
}

/// Skilling's transpose algorithm ("Programming the Hilbert curve", 2004).
fn hilbert_index(p: [u32; 3], bits: u32) -> u64 {
    if bits == 0 {
        return 0;
    }
    let mut x = p;
    let m = 1u32 << (bits - 1);
    // Inverse undo of excess work.
    let mut q = m;
    while q > 1 {
        let pm = q - 1;
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= pm;
            } else {
                let t = (x[0] ^ x[i]) & pm;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        q >>= 1;
    }
    // Gray encode.
    for i in 1..3 {
        x[i] ^= x[i - 1];
    }
    let mut t = 0;
    let mut q = m;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for v in x.iter_mut() {
        *v ^= t;
    }
    // Interleave the transposed bits, most significant first.
    let mut h = 0u64;
    for b in (0..bits).rev() {
        for v in x {
            h = (h << 1) | ((v >> b) & 1) as u64;
        }
    }
    h
}

/// The 2D Hilbert index of (x, y) in a square of side 2^bits (the classic rotate-and-flip).
fn hilbert_index_2d(mut x: u32, mut y: u32, bits: u32) -> u64 {
    let mut d = 0u64;
    let mut s = if bits == 0 { 0 } else { 1u32 << (bits - 1) };
    while s > 0 {
        let rx = u32::from(x & s != 0);
        let ry = u32::from(y & s != 0);
        d += (s as u64) * (s as u64) * ((3 * rx) ^ ry) as u64;
        if ry == 0 {
            if rx == 1 {
                // Flip the bits below s (higher bits are no longer read).
                x ^= s.wrapping_mul(2).wrapping_sub(1);
                y ^= s.wrapping_mul(2).wrapping_sub(1);
            }
            std::mem::swap(&mut x, &mut y);
        }
        s >>= 1;
    }
    d
}

fn morton_index(p: [u32; 3], bits: u32) -> u64 {
    let mut h = 0u64;
    for b in (0..bits).rev() {
        for v in [p[2], p[1], p[0]] {
            h = (h << 1) | ((v >> b) & 1) as u64;
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coords(id: u32, c: [u32; 3]) -> [i64; 3] {
        [
            (id % c[0]) as i64,
            ((id / c[0]) % c[1]) as i64,
            (id / (c[0] * c[1])) as i64,
        ]
    }

    #[test]
    fn hilbert_steps_are_face_neighbours_on_a_cube() {
        let c = [8, 8, 8];
        let order = Curve::Hilbert.order(c);
        assert_eq!(order.len(), 512);
        for w in order.windows(2) {
            let (a, b) = (coords(w[0], c), coords(w[1], c));
            let d: i64 = (0..3).map(|i| (a[i] - b[i]).abs()).sum();
            assert_eq!(d, 1, "{a:?} -> {b:?}");
        }
    }

    #[test]
    fn layer_hilbert_steps_are_neighbours_on_a_square() {
        let order = Curve::Hilbert.order_layer(8, 8);
        for w in order.windows(2) {
            let (a, b) = ((w[0] % 8, w[0] / 8), (w[1] % 8, w[1] / 8));
            let d = a.0.abs_diff(b.0) + a.1.abs_diff(b.1);
            assert_eq!(d, 1, "{a:?} -> {b:?}");
        }
        let mut odd = Curve::Hilbert.order_layer(5, 3);
        odd.sort_unstable();
        assert_eq!(odd, (0..15).collect::<Vec<_>>());
    }

    #[test]
    fn orders_are_permutations_on_odd_grids() {
        for curve in [Curve::Hilbert, Curve::Z] {
            let c = [5, 3, 7];
            let mut order = curve.order(c);
            order.sort_unstable();
            assert_eq!(order, (0..105).collect::<Vec<_>>());
            let ranks = curve.ranks(c);
            let order = curve.order(c);
            for (r, id) in order.iter().enumerate() {
                assert_eq!(ranks[*id as usize] as usize, r);
            }
        }
    }
}
