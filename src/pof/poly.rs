//! The paper's cubic polynomial encoding: D(θ, φ) ≈ Σ cₘ·xᵃyᵇ over the 10 monomials of
//! degree ≤ 3 (x = θ/180°, y = φ/360°), least-squares fitted to the minimum-filtered table,
//! then shifted down until it is ≤ that table at every sample view.

use super::views::ViewGrid;

/// Coefficients per polynomial.
pub const COEFFS: usize = 10;

fn monomials(x: f64, y: f64) -> [f64; COEFFS] {
    [
        1.0,
        x,
        y,
        x * x,
        x * y,
        y * y,
        x * x * x,
        x * x * y,
        x * y * y,
        y * y * y,
    ]
}

fn coords(views: &ViewGrid, i: usize, j: usize) -> (f64, f64) {
    (
        (i as f64 + 0.5) / views.n_theta as f64,
        j as f64 / views.n_phi as f64,
    )
}

/// The least-squares fit operator for a view grid: coefficients = `m` · values.
pub struct PolyFitter {
    views: ViewGrid,
    /// (AᵀA)⁻¹Aᵀ, COEFFS rows of `views.len()`.
    m: Vec<[f64; COEFFS]>,
}

impl PolyFitter {
    /// Builds the fit operator (once per view grid; shared by all bricks and bases).
    pub fn new(views: ViewGrid) -> PolyFitter {
        let rows: Vec<[f64; COEFFS]> = (0..views.n_theta)
            .flat_map(|i| (0..views.n_phi).map(move |j| (i, j)))
            .map(|(i, j)| {
                let (x, y) = coords(&views, i, j);
                monomials(x, y)
            })
            .collect();
        let mut ata = [[0f64; COEFFS]; COEFFS];
        for r in &rows {
            for a in 0..COEFFS {
                for b in 0..COEFFS {
                    ata[a][b] += r[a] * r[b];
                }
            }
        }
        let inv = invert(ata);
        let m = rows
            .iter()
            .map(|r| {
                let mut out = [0f64; COEFFS];
                for (a, o) in out.iter_mut().enumerate() {
                    *o = (0..COEFFS).map(|b| inv[a][b] * r[b]).sum();
                }
                out
            })
            .collect();
        PolyFitter { views, m }
    }

    /// Fits `table` (one value per view) and shifts the fit down so it never exceeds it.
    pub fn fit(&self, table: &[f32]) -> [f32; COEFFS] {
        let mut c = [0f64; COEFFS];
        for (row, &v) in self.m.iter().zip(table) {
            for a in 0..COEFFS {
                c[a] += row[a] * v as f64;
            }
        }
        let mut excess = 0f64;
        for i in 0..self.views.n_theta {
            for j in 0..self.views.n_phi {
                let (x, y) = coords(&self.views, i, j);
                let p: f64 = monomials(x, y).iter().zip(&c).map(|(m, k)| m * k).sum();
                excess = excess.max(p - table[i * self.views.n_phi + j] as f64);
            }
        }
        c[0] -= excess;
        // Round the constant down once more so f32 evaluation cannot creep above the table.
        let mut out = c.map(|v| v as f32);
        let worst = (0..self.views.len())
            .map(|v| {
                eval(
                    &out,
                    coords(&self.views, v / self.views.n_phi, v % self.views.n_phi),
                ) - table[v]
            })
            .fold(0f32, f32::max);
        out[0] -= worst * 1.0001 + f32::EPSILON;
        out
    }
}

/// Evaluates a polynomial at normalised (x, y) = (θ/180°, φ/360°); never below 0.
pub fn eval(c: &[f32; COEFFS], (x, y): (f64, f64)) -> f32 {
    let m = monomials(x, y);
    (m.iter().zip(c).map(|(m, k)| m * *k as f64).sum::<f64>()).max(0.0) as f32
}

fn invert(mut a: [[f64; COEFFS]; COEFFS]) -> [[f64; COEFFS]; COEFFS] {
    let mut inv = [[0f64; COEFFS]; COEFFS];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for col in 0..COEFFS {
        let piv = (col..COEFFS)
            .max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))
            .unwrap();
        a.swap(col, piv);
        inv.swap(col, piv);
        let d = a[col][col];
        for k in 0..COEFFS {
            a[col][k] /= d;
            inv[col][k] /= d;
        }
        for r in 0..COEFFS {
            if r != col {
                let f = a[r][col];
                for k in 0..COEFFS {
                    a[r][k] -= f * a[col][k];
                    inv[r][k] -= f * inv[col][k];
                }
            }
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_is_below_the_table_and_exact_for_cubics() {
        let views = ViewGrid {
            n_theta: 12,
            n_phi: 12,
        };
        let f = PolyFitter::new(views);
        let table: Vec<f32> = (0..views.len())
            .map(|v| {
                let (x, y) = coords(&views, v / 12, v % 12);
                (1.0 + x - 2.0 * x * y + y * y * y) as f32
            })
            .collect();
        let c = f.fit(&table);
        for v in 0..views.len() {
            let p = eval(&c, coords(&views, v / 12, v % 12));
            assert!(
                p <= table[v] && p > table[v] - 1e-3,
                "{v}: {p} vs {}",
                table[v]
            );
        }
        // A bumpy table: still never above it.
        let bumpy: Vec<f32> = (0..views.len()).map(|v| ((v * 37) % 11) as f32).collect();
        let c = f.fit(&bumpy);
        for v in 0..views.len() {
            assert!(eval(&c, coords(&views, v / 12, v % 12)) <= bumpy[v]);
        }
    }
}
