//! Value ranges of a decoded brick's voxels over windows, one per macro cell: what lets a
//! caster pass samples a TF maps to nothing without touching voxels.

/// Per macro cell (X fastest, `cells` a side) the min and max of the voxels of a cube `p`
/// voxels a side (X fastest; `value(i)` is voxel i) inside the window `span(c)` = [first,
/// end) on each axis, c the cell's index on that axis. Separable: each row's windows along
/// X, then those along Y of the rows' ranges, then along Z (min and max are the same in any
/// order; NaN is passed over by `f32::min`/`max` in either).
pub(crate) fn window_ranges(
    value: impl Fn(usize) -> f32,
    p: usize,
    cells: usize,
    span: impl Fn(usize) -> (usize, usize),
) -> Vec<(f32, f32)> {
    let spans: Vec<(usize, usize)> = (0..cells).map(span).collect();
    let empty = (f32::INFINITY, f32::NEG_INFINITY);
    let join = |(a, b): (f32, f32), (c, d): (f32, f32)| (a.min(c), b.max(d));
    // Along X: row (z, y), cell cx at (z·p + y)·cells + cx.
    let mut along_x = Vec::with_capacity(p * p * cells);
    for row in 0..p * p {
        for &(x0, x1) in &spans {
            along_x.push((x0..x1).fold(empty, |r, x| {
                let v = value(row * p + x);
                join(r, (v, v))
            }));
        }
    }
    // Along Y: plane z, cells (cy, cx) at (z·cells + cy)·cells + cx.
    let mut along_y = Vec::with_capacity(p * cells * cells);
    for z in 0..p {
        for &(y0, y1) in &spans {
            for cx in 0..cells {
                along_y
                    .push((y0..y1).fold(empty, |r, y| join(r, along_x[(z * p + y) * cells + cx])));
            }
        }
    }
    // Along Z.
    let mut ranges = Vec::with_capacity(cells * cells * cells);
    for &(z0, z1) in &spans {
        for cy in 0..cells {
            for cx in 0..cells {
                ranges.push((z0..z1).fold(empty, |r, z| {
                    join(r, along_y[(z * cells + cy) * cells + cx])
                }));
            }
        }
    }
    ranges
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separable_ranges_are_the_direct_ones() {
        // A 14³ cube of scrambled values (some NaN), 3 cells a side over overlapping windows.
        let p = 14;
        let values: Vec<f32> = (0..p * p * p)
            .map(|i| {
                if i % 97 == 5 {
                    f32::NAN
                } else {
                    ((i * 7919) % 1013) as f32 - 300.0
                }
            })
            .collect();
        let span = |c: usize| ((4 * c).saturating_sub(2), (4 * c + 7).min(p));
        let got = window_ranges(|i| values[i], p, 3, span);
        let mut k = 0;
        for cz in 0..3 {
            for cy in 0..3 {
                for cx in 0..3 {
                    let (mut mn, mut mx) = (f32::INFINITY, f32::NEG_INFINITY);
                    for z in span(cz).0..span(cz).1 {
                        for y in span(cy).0..span(cy).1 {
                            for x in span(cx).0..span(cx).1 {
                                let v = values[(z * p + y) * p + x];
                                mn = mn.min(v);
                                mx = mx.max(v);
                            }
                        }
                    }
                    assert_eq!(got[k], (mn, mx), "cell ({cx}, {cy}, {cz})");
                    k += 1;
                }
            }
        }
    }
}
