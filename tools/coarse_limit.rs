//! What limits a classified coarse level: a small self-contained orthographic caster (std
//! only, f64) over CThead or the headsq MRI head that draws one coarse level from several
//! per-coarse-voxel statistics, all computed in memory from level 0 under the frame's
//! weights, and measures each against the N×N-supersampled level-0 image (PSNR, RGB over
//! black, as `pofvol compare`). Run through `tools/coarse_limit.sh`.
//!
//! The camera is the renderer's default: orthographic, the bounding sphere just fitting the
//! image, (θ, φ) as `--theta --phi`. Samples lie at P₀ + nΔ·dir (P₀ on the image plane),
//! Δ = step·min spacing; level 0 classifies the trilinear value at each sample (post); a
//! coarse level l (voxel g covering level-0 voxels [2ˡg, 2ˡ(g+1))) is drawn by trilinear
//! interpolation of four channels (σ, σr, σg, σb), one sample per `stride` steps of length
//! stride·Δ, exactly as `raycast/classified.rs` draws them. Statistics (over the footprint's
//! 2³ sub-points per level-0 voxel, as `classes::compute`):
//!
//! * `values`: the mean of the values, classified at each sample (the value pyramid);
//! * `mean`: per basis the mean of σ and σc (linear in k; the plain means);
//! * `gamma L`: `mean` corrected as `classes::frame_channels` does, path L level voxels;
//! * `opacity L`: the mean over the footprint of the transmittance over a path of L level
//!   voxels, drawn as −ln(mean)/L (what a histogram of the values would give under any k);
//! * `blur`: the classified level-0 field box-averaged over 2ˡ voxels but kept at level-0
//!   resolution (the statistic's blur without the coarse grid's decimation).

use std::f64::consts::PI;
use std::io::Read;

struct Volume {
    dims: [usize; 3],
    spacing: [f64; 3],
    data: Vec<f32>,
}

struct Basis {
    opacity: Vec<(f64, f64)>,
    color: [f64; 3],
}

fn opacity_at(p: &[(f64, f64)], v: f64) -> f64 {
    if v < p[0].0 || v > p[p.len() - 1].0 {
        return 0.0;
    }
    for w in p.windows(2) {
        let ((x0, a0), (x1, a1)) = (w[0], w[1]);
        if v >= x0 && v <= x1 {
            return if x1 > x0 { a0 + (a1 - a0) * (v - x0) / (x1 - x0) } else { a1 };
        }
    }
    0.0
}

/// (σ, σr, σg, σb) of value `v` under weights `k`.
fn classify(bases: &[Basis], k: &[f64], v: f64) -> [f64; 4] {
    let mut o = [0.0; 4];
    for (b, &ki) in bases.iter().zip(k) {
        let s = ki * -(-opacity_at(&b.opacity, v)).ln_1p();
        o[0] += s;
        for c in 0..3 {
            o[c + 1] += s * b.color[c];
        }
    }
    o
}

fn at(dims: [usize; 3], i: [usize; 3]) -> usize {
    (i[2] * dims[1] + i[1]) * dims[0] + i[0]
}

/// Trilinear weights and corner indices of continuous index `u` (clamped into the grid).
fn corners(dims: [usize; 3], u: [f64; 3]) -> ([usize; 8], [f64; 8]) {
    let mut lo = [0usize; 3];
    let mut fr = [0f64; 3];
    for a in 0..3 {
        let x = u[a].clamp(0.0, (dims[a] - 1) as f64);
        let l = (x.floor() as usize).min(dims[a].saturating_sub(2));
        lo[a] = l;
        fr[a] = x - l as f64;
    }
    let mut idx = [0usize; 8];
    let mut w = [0f64; 8];
    for q in 0..8 {
        let b = [q & 1, (q >> 1) & 1, (q >> 2) & 1];
        let i = [0, 1, 2].map(|a| (lo[a] + b[a]).min(dims[a] - 1));
        idx[q] = at(dims, i);
        w[q] = (0..3).map(|a| if b[a] == 1 { fr[a] } else { 1.0 - fr[a] }).product();
    }
    (idx, w)
}

fn value(vol: &Volume, u: [f64; 3]) -> f64 {
    let (idx, w) = corners(vol.dims, u);
    (0..8).map(|q| w[q] * vol.data[idx[q]] as f64).sum()
}

/// A coarse level drawn from four channels per voxel, or from values.
enum Field {
    Values { dims: [usize; 3], data: Vec<f32>, factor: f64 },
    Channels { dims: [usize; 3], data: Vec<[f32; 4]>, factor: f64 },
}

struct Scene<'a> {
    vol: &'a Volume,
    bases: &'a [Basis],
    k: &'a [f64],
}

impl Scene<'_> {
    /// Per coarse voxel of level `l` the footprint's sub-point classifications, folded by
    /// `stat` into 4 channels.
    fn coarse(&self, l: u32, stat: &dyn Fn(&[[f64; 4]]) -> [f64; 4]) -> Field {
        let f = 1usize << l;
        let d0 = self.vol.dims;
        let dims = d0.map(|n| n.div_ceil(f));
        let mut data = vec![[0f32; 4]; dims[0] * dims[1] * dims[2]];
        let mut pts = Vec::new();
        for gz in 0..dims[2] {
            for gy in 0..dims[1] {
                for gx in 0..dims[0] {
                    pts.clear();
                    let g = [gx, gy, gz];
                    for z in g[2] * f..((g[2] + 1) * f).min(d0[2]) {
                        for y in g[1] * f..((g[1] + 1) * f).min(d0[1]) {
                            for x in g[0] * f..((g[0] + 1) * f).min(d0[0]) {
                                for q in 0..8 {
                                    let o = [q & 1, (q >> 1) & 1, (q >> 2) & 1]
                                        .map(|b| if b == 1 { 0.25 } else { -0.25 });
                                    let u = [x as f64 + o[0], y as f64 + o[1], z as f64 + o[2]];
                                    pts.push(classify(self.bases, self.k, value(self.vol, u)));
                                }
                            }
                        }
                    }
                    let s = stat(&pts);
                    data[at(dims, g)] = s.map(|x| x as f32);
                }
            }
        }
        Field::Channels { dims, data, factor: f as f64 }
    }

    fn value_means(&self, l: u32) -> Field {
        let f = 1usize << l;
        let d0 = self.vol.dims;
        let dims = d0.map(|n| n.div_ceil(f));
        let mut data = vec![0f32; dims[0] * dims[1] * dims[2]];
        for gz in 0..dims[2] {
            for gy in 0..dims[1] {
                for gx in 0..dims[0] {
                    let g = [gx, gy, gz];
                    let (mut s, mut n) = (0f64, 0f64);
                    for z in g[2] * f..((g[2] + 1) * f).min(d0[2]) {
                        for y in g[1] * f..((g[1] + 1) * f).min(d0[1]) {
                            for x in g[0] * f..((g[0] + 1) * f).min(d0[0]) {
                                s += self.vol.data[at(d0, [x, y, z])] as f64;
                                n += 1.0;
                            }
                        }
                    }
                    data[at(dims, g)] = (s / n) as f32;
                }
            }
        }
        Field::Values { dims, data, factor: f as f64 }
    }

    /// The classified level-0 field box-averaged over `f`³ voxels (centred), at level 0.
    fn blurred(&self, l: u32) -> Field {
        let f = 1i64 << l;
        let d0 = self.vol.dims;
        let n = d0[0] * d0[1] * d0[2];
        // Classified sub-point means per level-0 voxel, then a box over f voxels per axis.
        let mut cls = vec![[0f64; 4]; n];
        for z in 0..d0[2] {
            for y in 0..d0[1] {
                for x in 0..d0[0] {
                    let mut m = [0f64; 4];
                    for q in 0..8 {
                        let o = [q & 1, (q >> 1) & 1, (q >> 2) & 1]
                            .map(|b| if b == 1 { 0.25 } else { -0.25 });
                        let u = [x as f64 + o[0], y as f64 + o[1], z as f64 + o[2]];
                        let c = classify(self.bases, self.k, value(self.vol, u));
                        for i in 0..4 {
                            m[i] += c[i] / 8.0;
                        }
                    }
                    cls[at(d0, [x, y, z])] = m;
                }
            }
        }
        for a in 0..3 {
            let mut out = vec![[0f64; 4]; n];
            for z in 0..d0[2] {
                for y in 0..d0[1] {
                    for x in 0..d0[0] {
                        let i = [x, y, z];
                        let mut m = [0f64; 4];
                        // The box [i − f/2 + ½, i + f/2 − ½] in half-voxel weights: f + 1
                        // taps, the end ones halved (a box of width f centred on the voxel).
                        for t in -(f / 2)..=(f / 2) {
                            let w = if t.abs() == f / 2 { 0.5 } else { 1.0 } / f as f64;
                            let mut j = i;
                            j[a] = (i[a] as i64 + t).clamp(0, d0[a] as i64 - 1) as usize;
                            let c = cls[at(d0, j)];
                            for ch in 0..4 {
                                m[ch] += w * c[ch];
                            }
                        }
                        out[at(d0, i)] = m;
                    }
                }
            }
            cls = out;
        }
        Field::Channels { dims: d0, data: cls.iter().map(|c| c.map(|x| x as f32)).collect(), factor: 1.0 }
    }

    /// (σ, σc) at world point `p` of `field` (None: level 0, classified post).
    fn sample(&self, field: Option<&Field>, p: [f64; 3]) -> [f64; 4] {
        let u0 = [0, 1, 2].map(|a| p[a] / self.vol.spacing[a]);
        match field {
            None => classify(self.bases, self.k, value(self.vol, u0)),
            Some(Field::Values { dims, data, factor }) => {
                let u = u0.map(|x| (x + 0.5) / factor - 0.5);
                let (idx, w) = corners(*dims, u);
                let v: f64 = (0..8).map(|q| w[q] * data[idx[q]] as f64).sum();
                classify(self.bases, self.k, v)
            }
            Some(Field::Channels { dims, data, factor }) => {
                let u = u0.map(|x| (x + 0.5) / factor - 0.5);
                let (idx, w) = corners(*dims, u);
                let mut o = [0f64; 4];
                for q in 0..8 {
                    for c in 0..4 {
                        o[c] += w[q] * data[idx[q]][c] as f64;
                    }
                }
                o
            }
        }
    }

    /// The image (RGB, premultiplied over black) of `field` at `size`², `rays`² rays per
    /// pixel box-filtered, step Δ = `step`·min spacing, one sample per `stride` steps.
    fn render(&self, field: Option<&Field>, view: (f64, f64), size: usize, rays: usize, step: f64, stride: usize) -> Vec<[f64; 3]> {
        let sp = self.vol.spacing;
        let ext = [0, 1, 2].map(|a| (self.vol.dims[a] as f64 - 1.0) * sp[a]);
        let (t, ph) = (view.0 * PI / 180.0, view.1 * PI / 180.0);
        let d = norm([t.sin() * ph.cos(), t.sin() * ph.sin(), t.cos()]);
        let wu = if d[2].abs() > 0.999 { [0.0, 1.0, 0.0] } else { [0.0, 0.0, 1.0] };
        let up = norm(sub(wu, scale(d, dot(wu, d))));
        let right = norm(cross(up, d));
        let centre = ext.map(|e| e * 0.5);
        let radius = (dot(ext, ext).sqrt() * 0.5).max(0.5);
        let delta = step * sp.iter().cloned().fold(f64::INFINITY, f64::min);
        let dir = scale(d, -1.0);
        let mut img = vec![[0f64; 3]; size * size];
        for j in 0..size {
            for i in 0..size {
                let mut px = [0f64; 3];
                for sj in 0..rays {
                    for si in 0..rays {
                        let x = (i as f64 + (si as f64 + 0.5) / rays as f64) / size as f64 * 2.0 - 1.0;
                        let y = 1.0 - (j as f64 + (sj as f64 + 0.5) / rays as f64) / size as f64 * 2.0;
                        let o = add(add(add(centre, scale(d, radius)), scale(right, x * radius)), scale(up, y * radius));
                        // Steps n with P₀ + nΔ·dir inside the box.
                        let (mut t0, mut t1) = (0f64, f64::INFINITY);
                        for a in 0..3 {
                            if dir[a].abs() < 1e-12 {
                                if o[a] < 0.0 || o[a] > ext[a] {
                                    t1 = -1.0;
                                }
                            } else {
                                let (u, v) = ((0.0 - o[a]) / dir[a], (ext[a] - o[a]) / dir[a]);
                                t0 = t0.max(u.min(v));
                                t1 = t1.min(u.max(v));
                            }
                        }
                        if t1 <= t0 {
                            continue;
                        }
                        let (mut rgb, mut tr) = ([0f64; 3], 1f64);
                        let n0 = (t0 / delta).ceil() as i64;
                        let n1 = (t1 / delta).floor() as i64;
                        // Grouped along the whole ray: the first of each group of `stride`.
                        let mut n = n0.div_euclid(stride as i64) * stride as i64;
                        if n < n0 {
                            n += stride as i64;
                        }
                        while n <= n1 && tr > 1e-5 {
                            let p = add(o, scale(dir, n as f64 * delta));
                            let s = self.sample(field, p);
                            if s[0] > 0.0 {
                                let a = 1.0 - (-s[0] * delta * stride as f64).exp();
                                for c in 0..3 {
                                    rgb[c] += tr * a * s[c + 1] / s[0];
                                }
                                tr *= 1.0 - a;
                            }
                            n += stride as i64;
                        }
                        for c in 0..3 {
                            px[c] += rgb[c];
                        }
                    }
                }
                img[j * size + i] = px.map(|v| v / (rays * rays) as f64);
            }
        }
        img
    }
}

fn psnr(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let se: f64 = a.iter().zip(b).map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>()).sum();
    let rmse = (se / (3 * a.len()) as f64).sqrt();
    if rmse == 0.0 { 99.0 } else { 20.0 * (1.0 / rmse).log10() }
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] { [a[0] + b[0], a[1] + b[1], a[2] + b[2]] }
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] { [a[0] - b[0], a[1] - b[1], a[2] - b[2]] }
fn scale(a: [f64; 3], s: f64) -> [f64; 3] { a.map(|x| x * s) }
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 { a[0] * b[0] + a[1] * b[1] + a[2] * b[2] }
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] { [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]] }
fn norm(a: [f64; 3]) -> [f64; 3] { scale(a, 1.0 / dot(a, a).sqrt()) }

fn mean_stat(p: &[[f64; 4]]) -> [f64; 4] {
    let mut m = [0f64; 4];
    for x in p {
        for c in 0..4 {
            m[c] += x[c] / p.len() as f64;
        }
    }
    m
}

/// `classes::frame_channels`' correction over a path of `len` world units.
fn gamma_stat(p: &[[f64; 4]], len: f64) -> [f64; 4] {
    let m = mean_stat(p);
    if m[0] <= 0.0 {
        return m;
    }
    let var = p.iter().map(|x| (x[0] - m[0]).powi(2)).sum::<f64>() / p.len() as f64;
    let r = len * var / m[0];
    let s = if r > 0.0 { r.ln_1p() / r } else { 1.0 };
    m.map(|x| x * s)
}

/// From the same two moments as `gamma_stat`, the footprint as two points: clear with
/// probability p, σ₁ = μ + v/μ otherwise (1 − p = μ²/(μ² + v)), which has mean μ and
/// variance v; its mean transmittance over `len` drawn as an extinction.
fn twopoint_stat(p: &[[f64; 4]], len: f64) -> [f64; 4] {
    let m = mean_stat(p);
    if m[0] <= 0.0 {
        return m;
    }
    let var = p.iter().map(|x| (x[0] - m[0]).powi(2)).sum::<f64>() / p.len() as f64;
    let s1 = m[0] + var / m[0];
    let q = m[0] / s1;
    let tr = 1.0 - q + q * (-s1 * len).exp();
    let s = -tr.ln() / len;
    m.map(|x| x * s / m[0])
}

/// The footprint's mean transmittance over `len` world units, drawn as an extinction,
/// with the colour its mean premultiplied colour over that path.
fn opacity_stat(p: &[[f64; 4]], len: f64) -> [f64; 4] {
    let n = p.len() as f64;
    let (mut tr, mut col) = (0f64, [0f64; 3]);
    for x in p {
        let t = (-x[0] * len).exp();
        tr += t / n;
        if x[0] > 0.0 {
            for c in 0..3 {
                col[c] += (1.0 - t) * x[c + 1] / x[0] / n;
            }
        }
    }
    if tr >= 1.0 {
        return [0.0; 4];
    }
    let s = -tr.ln() / len;
    let a = 1.0 - tr;
    [s, s * col[0] / a, s * col[1] / a, s * col[2] / a]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, def: &str| -> String {
        args.iter().position(|a| a == name).map(|i| args[i + 1].clone()).unwrap_or(def.to_string())
    };
    let scene = arg("--scene", "cthead");
    let path = arg("--data", "");
    let size: usize = arg("--size", "64").parse().unwrap();
    let levels: Vec<u32> = arg("--levels", "1").split(',').map(|s| s.parse().unwrap()).collect();
    let views: Vec<(f64, f64)> = [(60.0, 30.0), (90.0, -90.0), (75.0, 250.0), (120.0, 160.0)]
        [..arg("--views", "4").parse().unwrap()].to_vec();
    let ss: usize = arg("--supersample", "4").parse().unwrap();
    let lens = |s: String| -> Vec<f64> { s.split(',').filter(|x| !x.is_empty()).map(|x| x.parse().unwrap()).collect() };
    let gammas = lens(arg("--gamma", "16"));
    let twopoints = lens(arg("--twopoint", ""));
    let opacities = lens(arg("--opacity", "2,4,8,16"));
    let k: Vec<f64> = arg("--k", "1,1").split(',').map(|s| s.parse().unwrap()).collect();
    let (dims, spacing, bases) = match scene.as_str() {
        "cthead" => ([256, 256, 113], [1.0, 1.0, 2.0], vec![
            Basis { opacity: vec![(900.0, 0.0), (1000.0, 0.05), (1200.0, 0.05), (1300.0, 0.0)], color: [0.9, 0.6, 0.5] },
            Basis { opacity: vec![(1400.0, 0.0), (2000.0, 0.8), (3272.0, 0.8)], color: [1.0, 1.0, 0.95] },
        ]),
        "headsq" => ([64, 64, 93], [3.2, 3.2, 1.5], vec![
            Basis { opacity: vec![(700.0, 0.0), (900.0, 0.05), (1150.0, 0.05), (1200.0, 0.0)], color: [0.9, 0.6, 0.5] },
            Basis { opacity: vec![(1400.0, 0.0), (2000.0, 0.8), (3926.0, 0.8)], color: [1.0, 1.0, 0.95] },
        ]),
        s => panic!("unknown scene {s}"),
    };
    let mut raw = Vec::new();
    std::fs::File::open(&path).expect("--data").read_to_end(&mut raw).unwrap();
    let data: Vec<f32> = raw.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]]) as f32).collect();
    assert_eq!(data.len(), dims[0] * dims[1] * dims[2]);
    let vol = Volume { dims, spacing, data };
    let sc = Scene { vol: &vol, bases: &bases, k: &k };
    let step = 0.5;
    let ms = spacing.iter().cloned().fold(f64::INFINITY, f64::min);
    let mut rows: Vec<(String, Vec<f64>)> = Vec::new();
    let add_row = |rows: &mut Vec<(String, Vec<f64>)>, name: String, v: usize, db: f64| {
        if let Some(r) = rows.iter_mut().find(|r| r.0 == name) {
            r.1.push(db);
        } else {
            assert_eq!(v, 0);
            rows.push((name, vec![db]));
        }
    };
    // Fields per level, built once for all views.
    let mut fields: Vec<(String, Field, usize)> = Vec::new();
    for &l in &levels {
        let f = 1usize << l;
        let lv = ms * f as f64; // a level voxel, world units
        let stride = f;
        fields.push((format!("L{l} values"), sc.value_means(l), stride));
        fields.push((format!("L{l} mean"), sc.coarse(l, &mean_stat), stride));
        for &len in &gammas {
            fields.push((format!("L{l} gamma {len}"), sc.coarse(l, &|p| gamma_stat(p, len * lv)), stride));
        }
        for &len in &twopoints {
            fields.push((format!("L{l} twopoint {len}"), sc.coarse(l, &|p| twopoint_stat(p, len * lv)), stride));
        }
        for &len in &opacities {
            fields.push((format!("L{l} opacity {len}"), sc.coarse(l, &|p| opacity_stat(p, len * lv)), stride));
        }
        if args.iter().any(|a| a == "--blur") {
            fields.push((format!("L{l} blur (mean, level-0 grid)"), sc.blurred(l), 1));
        }
    }
    for (vi, &view) in views.iter().enumerate() {
        let reference = sc.render(None, view, size, ss, step, 1);
        add_row(&mut rows, "L0 1 ray".into(), vi, psnr(&sc.render(None, view, size, 1, step, 1), &reference));
        add_row(&mut rows, "L0 2x2".into(), vi, psnr(&sc.render(None, view, size, 2, step, 1), &reference));
        for (name, field, stride) in &fields {
            let img = sc.render(Some(field), view, size, 1, step, *stride);
            add_row(&mut rows, format!("{name}, 1 ray"), vi, psnr(&img, &reference));
            if args.iter().any(|a| a == "--stride1") {
                let img = sc.render(Some(field), view, size, 1, step, 1);
                add_row(&mut rows, format!("{name}, 1 ray, stride 1"), vi, psnr(&img, &reference));
            }
            if !name.contains("values") && args.iter().any(|a| a == "--rays2") {
                let img = sc.render(Some(field), view, size, 2, step, *stride);
                add_row(&mut rows, format!("{name}, 2x2"), vi, psnr(&img, &reference));
            }
        }
        eprintln!("view {vi} done");
    }
    println!("{scene} {size}², k {k:?}, dB against the {ss}x{ss}-supersampled level 0, views {views:?}\n");
    println!("| image | per view dB | mean dB |");
    println!("|---|---|---|");
    for (name, v) in &rows {
        let per: Vec<String> = v.iter().map(|d| format!("{d:.2}")).collect();
        println!("| {name} | {} | {:.2} |", per.join(" / "), v.iter().sum::<f64>() / v.len() as f64);
    }
}
