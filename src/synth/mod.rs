//! Synthetic CT-like head phantom.
//!
//! [`Phantom`] produces a deterministic, anatomically plausible head on a voxel
//! grid of any size, slice by slice, so test volumes of arbitrary resolution
//! (up to tens of gigavoxels) can be generated without storing a source
//! dataset. See [`Phantom`] for the value scale and geometry.

mod source;

pub use source::PhantomSource;

/// A TF family for the phantom (CThead's u16 scale): faint skin, a solid skull.
pub const PHANTOM_TF: &str = r#"{ "bases": [
    { "name": "skin", "opacity": [[900, 0.0], [1000, 0.03], [1150, 0.03], [1250, 0.0]],
      "color": [[900, 0.95, 0.65, 0.55], [1250, 0.95, 0.7, 0.6]] },
    { "name": "bone", "opacity": [[1450, 0.0], [1900, 0.25], [2600, 0.6]],
      "color": [[1450, 0.9, 0.85, 0.7], [2600, 1.0, 1.0, 0.95]] } ],
  "weights": [0.6, 1.0] }
"#;

/// Width in voxels of the smooth ramp used for every tissue boundary.
///
/// 1.5 voxels removes staircase aliasing while keeping edges crisp.
const EDGE_W: f32 = 1.5;
/// Half of [`EDGE_W`]: a boundary has no influence once a voxel is farther
/// than this from it.
const EDGE_HW: f64 = 0.75;
/// "Far outside everything" distance; finite so arithmetic never makes NaNs.
const FAR: f32 = 1.0e30;

// Tissue values on CThead's u16 scale (air ~0, water ~1000, bone 1600+).
const AIR: f32 = 40.0;
const DERMIS: f32 = 1105.0;
const SOFT: f32 = 1062.0;
const FAT: f32 = 1002.0;
const CARTILAGE: f32 = 1100.0;
const CSF: f32 = 1010.0;
const GREY: f32 = 1080.0;
const WHITE: f32 = 1050.0;
const CORTICAL: f32 = 2250.0;
const DIPLOE: f32 = 1700.0;
const MANDIBLE: f32 = 2100.0;
const TEETH: f32 = 2550.0;
const VERTEBRA_SHELL: f32 = 1950.0;
const VERTEBRA_BODY: f32 = 1650.0;
const DISC: f32 = 1095.0;
const SCLERA: f32 = 1072.0;
const VITREOUS: f32 = 1015.0;
const LENS: f32 = 1120.0;

/// Noise lattice spacings in voxels (fine and coarse octave).
const NOISE_FINE: usize = 3;
const NOISE_COARSE: usize = 8;
/// Octave weights; they sum to 1 so the combined noise stays in [-1, 1].
const NOISE_FINE_AMP: f32 = 0.55;
const NOISE_COARSE_AMP: f32 = 0.45;

/// A deterministic CT-like head phantom on a voxel grid of any size.
///
/// # Value scale (u16, like the real CThead CT)
///
/// | tissue                                   | value         |
/// |------------------------------------------|---------------|
/// | air (outside, trachea, nasal, sinuses)   | ~20–60        |
/// | orbital fat / CSF / vitreous             | ~1000–1015    |
/// | brain (white / grey matter)              | ~1050 / ~1080 |
/// | scalp, muscle, cartilage, skin, lens     | ~1060–1120    |
/// | diploë, vertebral bodies                 | ~1650–1700    |
/// | cortical bone, mandible, vertebra shells | ~1950–2250    |
/// | teeth                                    | ~2550         |
/// | seeded brain lesions / calcifications    | 1000–1950     |
///
/// Smooth value noise (±20 in air, ±30 on soft tissue, ±40 on bone) is added
/// on top, so dividing by 16 gives a sensible u8 volume.
///
/// # Geometry
///
/// Everything is laid out in normalised box coordinates (each axis mapped to
/// [-1, 1]), so the head fills most of the box for any, even anisotropic,
/// `dims`. Axes follow CThead: `x` is left–right, `y = 0` is the face (front)
/// and `z = 0` is the top of the head.
///
/// * Cranium: an ellipsoid spanning ~86–87 % of x and y and most of z. It has
///   a scalp layer (3.5–5.5 % of the radius, smoothly varying), a skull shell
///   of ~10 % of the radius (outer and inner cortical tables around a
///   diploë), a thin CSF gap, grey-matter cortex and white matter. A sloping
///   skull base (just above the eyes at the front, low at the back) closes
///   the brain cavity; below it the skull shell encloses facial soft tissue
///   with a nasal cavity and two maxillary sinuses (air).
/// * Two lateral ventricles and a third ventricle (CSF).
/// * Two eye balls in front, a little below mid-height, with lens, vitreous,
///   sclera, orbital fat and a bony orbit cup that opens to the front.
/// * A nose bump, a jaw with a U-shaped mandible and a row of teeth, and a
///   neck reaching the bottom of the box with a segmented spine and a trachea.
/// * A few seed-dependent small lesions/calcifications in the brain; the
///   seed also jitters thicknesses and feature sizes slightly.
///
/// Every boundary is a smooth step (~1.5 voxels wide) on a first-order
/// signed distance in voxels, so edges are anti-aliased at any resolution.
///
/// # Determinism
///
/// Each voxel is a pure function of `(dims, seed, x, y, z)` computed with
/// IEEE-exact operations only (+, −, ×, ÷, √, no transcendental functions,
/// no fused multiply-add), so the output is bit-identical on every machine
/// and for any slice order or thread count.
pub struct Phantom {
    dims: [u64; 3],
    /// Half box extents in voxels; the working frame is centred on the box.
    half: [f64; 3],
    /// Centred x coordinate of every column, in voxels.
    px: Vec<f32>,
    /// `1 / half[0]`: converts a centred x to the normalised coordinate.
    inv_half_x: f32,
    /// When false every feature is evaluated on the whole row; only used by
    /// tests to check that interval culling does not change the output.
    cull: bool,
    noise_seed: [u64; 2],

    head: Ellipsoid,
    /// Scalp thickness (fraction of the cranium radius) as a polynomial.
    scalp: Thickness,
    /// Skull thickness (fraction of the cranium radius) as a polynomial.
    skull: Thickness,
    /// Mean skull-outer level, used to keep the orbit cups inside the skull.
    skull_outer_mean: f32,
    /// Skull base: the plane `w − slope·v = h` (normalised coordinates)
    /// separating the brain from the face; below it lies a bony plate and
    /// then facial soft tissue.
    floor_slope: f64,
    floor_h: f64,
    /// `|∇(w − slope·v)|` in voxel units: converts plane values to voxels.
    floor_grad: f64,
    /// Offsets (in plane units) of the CSF/cortex boundaries and of the plate
    /// bottom from the cranial floor.
    floor_csf: f64,
    floor_cortex: f64,
    floor_plate: f64,
    /// Dermis thickness in voxels.
    dermis: f32,
    /// Blend radius (voxels) of the smooth union forming the outer skin.
    blend: f32,

    jaw: Ellipsoid,
    /// Mandible/teeth slabs: z planes (centred voxels) and a y limit.
    teeth_z: [f64; 2],
    mandible_z: [f64; 2],
    mandible_y_max: f64,
    nose: Ellipsoid,
    /// Air spaces of the face: nasal cavity and two maxillary sinuses.
    nasal: Ellipsoid,
    sinuses: [Ellipsoid; 2],
    neck: Ellipsoid,
    neck_top: f64,
    spine: Ellipsoid,
    spine_top: f64,
    /// Cortical shell thickness of the vertebrae along z, in voxels.
    spine_shell: f64,
    /// Vertebra period along z, in voxels.
    spine_period: f64,
    trachea: Ellipsoid,
    trachea_top: f64,
    eyes: [Ellipsoid; 2],
    lenses: [Ellipsoid; 2],
    ventricles: [Ellipsoid; 3],
    /// Small seed-dependent structures and their values.
    blobs: Vec<(Ellipsoid, f32)>,
}

impl Phantom {
    /// Builds the phantom for a `dims` = (X, Y, Z) voxel grid.
    ///
    /// `seed` changes the noise, the small brain structures and slightly
    /// jitters sizes and thicknesses; the overall anatomy stays the same.
    /// Zero-sized axes are accepted (they produce empty slices).
    pub fn new(dims: [u64; 3], seed: u64) -> Phantom {
        // Geometry is defined on a box of at least one voxel per axis so that
        // degenerate dims never cause divisions by zero.
        let half = dims.map(|d| d.max(1) as f64 * 0.5);
        let min_half = half[0].min(half[1]).min(half[2]);
        let mut rng = SplitMix(seed ^ 0x005E_ED0F_4EAD_u64);

        let blend = (0.06 * min_half).max(0.5);
        // Union members must be evaluated wherever the smooth union could
        // still pull the skin surface within one edge ramp of a voxel.
        let union_margin = EDGE_HW + 1.25 * blend + 1.0;
        let inner_margin = EDGE_HW + 1.0;
        let e = |c: [f64; 3], r: [f64; 3], level: f64, margin: f64| {
            Ellipsoid::new(half, c, r, level, margin)
        };

        let head = e([0.0, 0.03, -0.10], [0.86, 0.87, 0.80], 1.0, union_margin);
        let scalp = Thickness::seeded(&mut rng, 0.045, 0.22);
        let skull = Thickness::seeded(&mut rng, 0.10, 0.11);

        let jaw = e([0.0, -0.20, 0.42], [0.58, 0.56, 0.40], 1.0, union_margin);
        let z = |w: f64| w * half[2];
        let nose_s = rng.range(0.92, 1.08);
        // Sheared so the tip (bottom) sticks out further than the bridge.
        let nose = e(
            [0.0, -0.735, 0.30],
            [0.075 * nose_s, 0.12 * nose_s, 0.17 * nose_s],
            1.0,
            union_margin,
        )
        .sheared(-0.35 * half[1] / half[2]);
        let nasal = e([0.0, -0.49, 0.32], [0.04, 0.17, 0.10], 1.0, inner_margin);
        let sinus = |sx: f64| {
            e(
                [sx * 0.21, -0.42, 0.33],
                [0.10, 0.13, 0.085],
                1.2,
                inner_margin,
            )
        };
        let inf = f64::INFINITY;
        let neck = e([0.0, 0.12, 0.0], [0.47, 0.50, inf], 1.0, union_margin);
        let spine = e([0.0, 0.38, 0.0], [0.10, 0.10, inf], 1.0, inner_margin);
        let trachea = e([0.0, -0.12, 0.0], [0.07, 0.06, inf], 1.0, inner_margin);

        let eye_s = rng.range(0.96, 1.04);
        let eye_r = 0.12 * eye_s;
        let eye = |sx: f64| e([sx * 0.30, -0.58, 0.12], [eye_r; 3], 1.5, inner_margin);
        let lens = |sx: f64| {
            e(
                [sx * 0.30, -0.58 - 0.8 * eye_r, 0.12],
                [0.38 * eye_r, 0.16 * eye_r, 0.38 * eye_r],
                1.0,
                inner_margin,
            )
        };

        let vs = rng.range(0.9, 1.1);
        let vy = rng.range(-0.02, 0.02);
        let lateral = |sx: f64| {
            e(
                [sx * 0.10, vy, -0.15],
                [0.06 * vs, 0.28 * vs, 0.13 * vs],
                1.0,
                inner_margin,
            )
        };
        let third = e(
            [0.0, 0.05 + vy, 0.05],
            [0.02, 0.10, 0.08 * vs],
            1.0,
            inner_margin,
        );

        // Seed-dependent small structures well inside the brain: half are
        // calcification-like (bright), half lesion-like (dark).
        let mut blobs = Vec::new();
        for i in 0..6 {
            let p = loop {
                let p = [
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                    rng.range(-1.0, 1.0),
                ];
                if p[0] * p[0] + p[1] * p[1] + p[2] * p[2] < 0.45 {
                    break p;
                }
            };
            let c = [p[0] * 0.86, 0.03 + p[1] * 0.87, -0.10 + p[2] * 0.80];
            let r = rng.range(0.012, 0.035);
            let v = if i % 2 == 0 {
                rng.range(1450.0, 1950.0)
            } else {
                rng.range(1000.0, 1030.0)
            };
            blobs.push((e(c, [r; 3], 1.0, inner_margin), v as f32));
        }

        let px0 = 0.5 - half[0];
        Phantom {
            dims,
            half,
            px: (0..dims[0]).map(|x| (x as f64 + px0) as f32).collect(),
            inv_half_x: (1.0 / half[0]) as f32,
            cull: true,
            noise_seed: [mix64(seed ^ 0xA11CE), mix64(seed ^ 0xB0B)],
            head,
            scalp,
            skull,
            skull_outer_mean: (1.0 - scalp.mean) as f32,
            // Just above the eyes at the front, low (cerebellum) at the back.
            floor_slope: 0.475,
            floor_h: 0.265,
            floor_grad: (0.475 * 0.475 / (half[1] * half[1]) + 1.0 / (half[2] * half[2])).sqrt(),
            floor_csf: 0.012 * 0.8,
            floor_cortex: 0.062 * 0.8,
            floor_plate: skull.mean * 0.6 * 0.8,
            dermis: (0.012 * min_half).max(1.0) as f32,
            blend: blend as f32,
            jaw,
            teeth_z: [z(0.40), z(0.49)],
            mandible_z: [z(0.49), z(0.74)],
            mandible_y_max: -0.05 * half[1],
            nose,
            nasal,
            sinuses: [sinus(-1.0), sinus(1.0)],
            neck,
            neck_top: z(0.20),
            spine,
            spine_top: z(0.53),
            spine_shell: 0.025 * half[2],
            spine_period: 0.11 * half[2],
            trachea,
            trachea_top: z(0.66),
            eyes: [eye(-1.0), eye(1.0)],
            lenses: [lens(-1.0), lens(1.0)],
            ventricles: [lateral(-1.0), lateral(1.0), third],
            blobs,
        }
    }

    /// The grid size this phantom was built for.
    pub fn dims(&self) -> [u64; 3] {
        self.dims
    }

    /// Fills one Z-slice (X fastest, len = X*Y) with values on CThead's u16
    /// scale.
    ///
    /// # Panics
    ///
    /// If `out.len() != X * Y`.
    pub fn fill_slice_u16(&self, z: u64, out: &mut [u16]) {
        let nx = self.dims[0] as usize;
        let ny = self.dims[1] as usize;
        assert_eq!(out.len(), nx * ny, "slice buffer must hold X*Y voxels");
        if out.is_empty() {
            return;
        }
        let pz = z as f64 + 0.5 - self.half[2];
        // Noise planes are interpolated along z once per slice, so each row
        // only needs a 1-D interpolation (a few flops per voxel).
        let fine = NoisePlane::<NOISE_FINE>::new(self.noise_seed[0], nx, ny, z);
        let coarse = NoisePlane::<NOISE_COARSE>::new(self.noise_seed[1], nx, ny, z);
        let slice = self.slice_terms(pz);

        let mut noise = vec![0.0f32; nx];
        let mut val = vec![0.0f32; nx];
        let mut dout = vec![0.0f32; nx];
        let mut line = Vec::new();
        let (t_derm, air) = (self.dermis, AIR);
        for (y, row) in out.chunks_exact_mut(nx).enumerate() {
            noise.fill(0.0);
            fine.add_row(y, NOISE_FINE_AMP, &mut line, &mut noise);
            coarse.add_row(y, NOISE_COARSE_AMP, &mut line, &mut noise);
            let py = y as f64 + 0.5 - self.half[1];
            self.tissue_row(&slice, py, pz, &mut val, &mut dout);
            for (((o, &n), &v), &d) in row.iter_mut().zip(&noise).zip(&val).zip(&dout) {
                // Air → dermis at the skin surface, dermis → tissue beneath.
                let base = air + inside(d) * (DERMIS - air) + inside(d + t_derm) * (v - DERMIS);
                // Denser tissue gets slightly stronger texture, as in CT.
                let amp = 20.0 + 0.01 * base;
                *o = ((base + n * amp).clamp(0.0, 4095.0) + 0.5) as u16;
            }
        }
    }

    /// Per-slice constants (everything depending on z only).
    fn slice_terms(&self, pz: f64) -> SliceTerms {
        let w = pz / self.half[2];
        let slab = |lo: f64, hi: f64| inside_f64(lo - pz) * inside_f64(pz - hi);
        // Vertebrae repeat along z with a disc in the middle of each period.
        let t = (pz - self.spine_top).rem_euclid(self.spine_period);
        let disc = inside_f64((t - 0.5 * self.spine_period).abs() - 0.1 * self.spine_period);
        SliceTerms {
            w,
            teeth: slab(self.teeth_z[0], self.teeth_z[1]) as f32,
            mandible: slab(self.mandible_z[0], self.mandible_z[1]) as f32,
            neck_cap: (self.neck_top - pz) as f32,
            spine_cap: (self.spine_top - pz) as f32,
            spine_inner_cap: (self.spine_top + self.spine_shell - pz) as f32,
            trachea_cap: (self.trachea_top - pz) as f32,
            spine_shell_val: VERTEBRA_SHELL + disc as f32 * (DISC - VERTEBRA_SHELL),
            spine_body_val: VERTEBRA_BODY + disc as f32 * (DISC - VERTEBRA_BODY),
        }
    }

    /// Computes the tissue value beneath the skin (`val`) and the signed
    /// voxel distance to the outer skin surface (`dout`) for one row.
    ///
    /// Each feature is only evaluated on the x interval where it can have an
    /// effect, which keeps the cost per voxel low.
    fn tissue_row(&self, s: &SliceTerms, py: f64, pz: f64, val: &mut [f32], dout: &mut [f32]) {
        val.fill(SOFT);
        dout.fill(FAR);
        let px = &self.px[..];
        let nx = px.len();
        let px0 = 0.5 - self.half[0];
        let row = |e: &Ellipsoid| e.row(px0, nx, py, pz, self.cull);
        let v = py / self.half[1];
        let ihx = self.inv_half_x;

        // Cranium: scalp, skull tables, diploë, CSF, cortex, white matter.
        let h = row(&self.head);
        {
            // Skull-base plane distances (voxels) are constant along a row.
            let ig = 1.0 / self.floor_grad;
            let fp = (s.w - self.floor_slope * v - self.floor_h) * ig;
            let (f3, f4, f5) = (
                fp as f32,
                (fp + self.floor_csf * ig) as f32,
                (fp + self.floor_cortex * ig) as f32,
            );
            let f_face = (self.floor_plate * ig - fp) as f32;
            let (sc0, sc1, sc2) = self.scalp.row(v, s.w);
            let (sk0, sk1, sk2) = self.skull.row(v, s.w);
            let r = h.range();
            for ((vo, d), &p) in val[r.clone()]
                .iter_mut()
                .zip(&mut dout[r.clone()])
                .zip(&px[r])
            {
                let (k2, g) = h.eval(p);
                let u = p * ihx;
                let c0 = 1.0 - (sc0 + u * (sc1 + u * sc2));
                let t = sk0 + u * (sk1 + u * sk2);
                let c1 = c0 - 0.3 * t;
                let c2 = c0 - 0.7 * t;
                let c3 = c0 - t;
                let c4 = c3 - 0.012;
                let c5 = c4 - 0.05;
                let dist = |c: f32| (k2 - c * c) * g;
                let m = |c: f32| inside(dist(c));
                let d3 = dist(c3);
                *d = (k2 - 1.0) * g;
                // Nested layers, outermost first; the inner ones are clipped
                // by the skull base, below which lie the plate and the face.
                *vo = SOFT
                    + m(c0) * (CORTICAL - SOFT)
                    + m(c1) * (DIPLOE - CORTICAL)
                    + m(c2) * (CORTICAL - DIPLOE)
                    + inside(d3.max(f3)) * (CSF - CORTICAL)
                    + inside(dist(c4).max(f4)) * (GREY - CSF)
                    + inside(dist(c5).max(f5)) * (WHITE - GREY)
                    + inside(d3.max(f_face)) * (SOFT - CORTICAL);
            }
        }

        let (blend, inv_blend) = (self.blend, 1.0 / self.blend);
        // Jaw: joins the skin surface and carries the mandible and teeth.
        {
            let j = row(&self.jaw);
            let front = inside_f64(py - self.mandible_y_max) as f32;
            let (teeth, mand) = (s.teeth * front, s.mandible * front);
            let r = j.range();
            for ((vo, d), &p) in val[r.clone()]
                .iter_mut()
                .zip(&mut dout[r.clone()])
                .zip(&px[r])
            {
                let (k2, g) = j.eval(p);
                *d = smin(*d, (k2 - 1.0) * g, blend, inv_blend);
                let shell = inside((k2 - 0.93 * 0.93) * g) * (1.0 - inside((k2 - 0.81 * 0.81) * g));
                *vo += shell * (teeth * (TEETH - *vo) + mand * (MANDIBLE - *vo));
            }
        }
        // Neck: a vertical cylinder capped inside the head.
        {
            let k = row(&self.neck);
            let r = if s.neck_cap < (EDGE_HW + 1.25 * blend as f64 + 1.0) as f32 {
                k.range()
            } else {
                0..0
            };
            for (d, &p) in dout[r.clone()].iter_mut().zip(&px[r]) {
                let (k2, g) = k.eval(p);
                *d = smin(*d, ((k2 - 1.0) * g).max(s.neck_cap), blend, inv_blend);
            }
        }
        // Nose: joins the skin surface, cartilage inside.
        {
            let n = row(&self.nose);
            let r = n.range();
            for ((vo, d), &p) in val[r.clone()]
                .iter_mut()
                .zip(&mut dout[r.clone()])
                .zip(&px[r])
            {
                let (k2, g) = n.eval(p);
                *d = smin(*d, (k2 - 1.0) * g, blend, inv_blend);
                *vo += inside((k2 - 0.7 * 0.7) * g) * (CARTILAGE - *vo);
            }
        }
        // Spine: segmented vertebrae (cortical shell, cancellous body, discs).
        if s.spine_cap < (EDGE_HW + 1.0) as f32 {
            let sp = row(&self.spine);
            let r = sp.range();
            for (vo, &p) in val[r.clone()].iter_mut().zip(&px[r]) {
                let (k2, g) = sp.eval(p);
                let outer = inside(((k2 - 1.0) * g).max(s.spine_cap));
                let inner = inside(((k2 - 0.72 * 0.72) * g).max(s.spine_inner_cap));
                *vo += outer * (s.spine_shell_val - *vo);
                *vo += inner * (s.spine_body_val - *vo);
            }
        }
        // Trachea: an air tube down the front of the neck.
        if s.trachea_cap < (EDGE_HW + 1.0) as f32 {
            let t = row(&self.trachea);
            let r = t.range();
            for (vo, &p) in val[r.clone()].iter_mut().zip(&px[r]) {
                let (k2, g) = t.eval(p);
                *vo += inside(((k2 - 1.0) * g).max(s.trachea_cap)) * (AIR - *vo);
            }
        }
        // Nasal cavity (air) and maxillary sinuses (air in a thin bony wall).
        {
            let n = row(&self.nasal);
            let r = n.range();
            for (vo, &p) in val[r.clone()].iter_mut().zip(&px[r]) {
                let (k2, g) = n.eval(p);
                *vo += inside((k2 - 1.0) * g) * (AIR - *vo);
            }
        }
        for sinus in &self.sinuses {
            let sn = row(sinus);
            let r = sn.range();
            for (vo, &p) in val[r.clone()].iter_mut().zip(&px[r]) {
                let (k2, g) = sn.eval(p);
                *vo += inside((k2 - 1.2 * 1.2) * g) * (CORTICAL - *vo);
                *vo += inside((k2 - 1.0) * g) * (AIR - *vo);
            }
        }
        // Ventricles and small structures simply replace the brain value.
        for (e, value) in self
            .ventricles
            .iter()
            .map(|e| (e, CSF))
            .chain(self.blobs.iter().map(|(e, v)| (e, *v)))
        {
            let b = row(e);
            let r = b.range();
            for (vo, &p) in val[r.clone()].iter_mut().zip(&px[r]) {
                let (k2, g) = b.eval(p);
                *vo += inside((k2 - 1.0) * g) * (value - *vo);
            }
        }
        // Eyes: bony orbit cup (only inside the skull, so it opens to the
        // front), orbital fat, sclera, vitreous, then the lens.
        let c0 = self.skull_outer_mean;
        for (eye, lens) in self.eyes.iter().zip(&self.lenses) {
            let e = row(eye);
            let r = e.range();
            for (vo, &p) in val[r.clone()].iter_mut().zip(&px[r]) {
                let (k2, g) = e.eval(p);
                let (hk2, hg) = h.eval(p);
                let cup = inside((k2 - 1.5 * 1.5) * g) * inside((hk2 - c0 * c0) * hg);
                *vo += cup * (CORTICAL - *vo);
                *vo += inside((k2 - 1.3 * 1.3) * g) * (FAT - *vo);
                *vo += inside((k2 - 1.0) * g) * (SCLERA - *vo);
                *vo += inside((k2 - 0.88 * 0.88) * g) * (VITREOUS - *vo);
            }
            let l = row(lens);
            let r = l.range();
            for (vo, &p) in val[r.clone()].iter_mut().zip(&px[r]) {
                let (k2, g) = l.eval(p);
                *vo += inside((k2 - 1.0) * g) * (LENS - *vo);
            }
        }
    }
}

/// Terms of one slice shared by all its rows.
struct SliceTerms {
    /// Normalised z of the slice.
    w: f64,
    /// Inside-masks of the teeth and mandible z slabs.
    teeth: f32,
    mandible: f32,
    /// Signed z distances (voxels) to the top caps of the cylinders.
    neck_cap: f32,
    spine_cap: f32,
    spine_inner_cap: f32,
    trachea_cap: f32,
    /// Vertebra values at this z (bone or disc).
    spine_shell_val: f32,
    spine_body_val: f32,
}

/// Smooth inside indicator of a signed distance `d` in voxels: 1 inside
/// (d < 0), 0 outside, with a C¹ ramp of [`EDGE_W`] voxels centred on 0.
#[inline(always)]
fn inside(d: f32) -> f32 {
    let t = (0.5 - d * (1.0 / EDGE_W)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// [`inside`] in f64, for per-slice and per-row terms.
fn inside_f64(d: f64) -> f64 {
    let t = (0.5 - d / EDGE_W as f64).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Polynomial smooth minimum with blend radius `r` (exactly `min` once the
/// arguments differ by more than `r`).
#[inline(always)]
fn smin(a: f32, b: f32, r: f32, inv_r: f32) -> f32 {
    let h = (r - (a - b).abs()).max(0.0) * inv_r;
    a.min(b) - h * h * r * 0.25
}

/// Axis-aligned ellipsoid (or elliptic cylinder, with an infinite radius) in
/// the centred voxel frame.
#[derive(Clone, Copy, Debug)]
struct Ellipsoid {
    c: [f64; 3],
    r: [f64; 3],
    /// The y centre moves by `shear · (z − c_z)` (voxels per voxel).
    shear: f64,
    /// Normalised radius `k = |(p - c) / r|` beyond which the feature has no
    /// effect (see [`Ellipsoid::new`]).
    reach: f64,
}

impl Ellipsoid {
    /// Builds an ellipsoid from normalised centre/radii; `level` is the
    /// largest normalised radius whose boundary is used and `margin` the
    /// voxel distance from it that must still be evaluated.
    fn new(half: [f64; 3], c: [f64; 3], r: [f64; 3], level: f64, margin: f64) -> Ellipsoid {
        let c = [c[0] * half[0], c[1] * half[1], c[2] * half[2]];
        let r = [r[0] * half[0], r[1] * half[1], r[2] * half[2]];
        debug_assert!(r[0].is_finite(), "x radius must be finite");
        let r_min = r[0].min(r[1]).min(r[2]);
        // The distance estimate d = (k² − c²) / (2|p/r²|) satisfies
        // d ≥ (k² − c²)·r_min / (2k); solving for d = margin gives the k
        // beyond which every level ≤ `level` is farther than `margin`.
        let q = margin / r_min;
        let reach = (q + (q * q + level * level).sqrt()) * 1.001 + 1e-6;
        Ellipsoid {
            c,
            r,
            shear: 0.0,
            reach,
        }
    }

    /// Shears the ellipsoid along y as z changes (see [`Ellipsoid::shear`]).
    fn sheared(self, shear: f64) -> Ellipsoid {
        Ellipsoid { shear, ..self }
    }

    /// Precomputes the y/z part of the quadratic forms for one row and the
    /// x interval (`x0..x1`) where the feature can matter.
    fn row(&self, px0: f64, nx: usize, py: f64, pz: f64, cull: bool) -> ERow {
        let dz = pz - self.c[2];
        let dy = py - self.c[1] - self.shear * dz;
        let (ry2, rz2) = (self.r[1] * self.r[1], self.r[2] * self.r[2]);
        let b = dy * dy / ry2 + dz * dz / rz2;
        let b1 = dy * dy / (ry2 * ry2) + dz * dz / (rz2 * rz2);
        let rx2 = self.r[0] * self.r[0];
        let reach2 = self.reach * self.reach;
        let (x0, x1) = if !cull {
            (0, nx)
        } else if b >= reach2 {
            (0, 0)
        } else {
            let hw = self.r[0] * (reach2 - b).sqrt();
            // One voxel of slack on each side absorbs f32 rounding.
            let lo = (self.c[0] - hw - px0).floor() - 1.0;
            let hi = (self.c[0] + hw - px0).ceil() + 2.0;
            let clampi = |v: f64| v.clamp(0.0, nx as f64) as usize;
            (clampi(lo), clampi(hi))
        };
        ERow {
            cx: self.c[0] as f32,
            ir2: (1.0 / rx2) as f32,
            ir4: (1.0 / (rx2 * rx2)) as f32,
            b: b as f32,
            b1: b1 as f32,
            x0,
            x1,
        }
    }
}

/// An ellipsoid restricted to one row: evaluates the squared normalised
/// radius and the factor converting level differences to voxel distances.
struct ERow {
    cx: f32,
    ir2: f32,
    ir4: f32,
    b: f32,
    b1: f32,
    x0: usize,
    x1: usize,
}

impl ERow {
    fn range(&self) -> std::ops::Range<usize> {
        self.x0..self.x1
    }

    /// Returns `(k², g)` at centred x `p`, where `(k² − c²)·g` is a signed
    /// voxel distance to the level-`c` surface, accurate near that surface
    /// (a first-order estimate using the gradient of k²).
    #[inline(always)]
    fn eval(&self, p: f32) -> (f32, f32) {
        let e = p - self.cx;
        let e2 = e * e;
        let k2 = e2 * self.ir2 + self.b;
        let grad2 = e2 * self.ir4 + self.b1;
        (k2, 0.5 / grad2.max(1e-30).sqrt())
    }
}

/// A thickness (fraction of the radius) varying smoothly over the head:
/// `mean · (1 + a·u² + b·v + c·w + d·u·v)` in normalised coordinates.
#[derive(Clone, Copy, Debug)]
struct Thickness {
    mean: f64,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
}

impl Thickness {
    /// Seeded coefficients whose total relative variation is at most `var`.
    fn seeded(rng: &mut SplitMix, mean: f64, var: f64) -> Thickness {
        let mut t = || rng.range(-0.25, 0.25) * var;
        Thickness {
            mean,
            a: t(),
            b: t(),
            c: t(),
            d: t(),
        }
    }

    /// Coefficients `(t0, t1, t2)` of `t0 + t1·u + t2·u²` for one row.
    fn row(&self, v: f64, w: f64) -> (f32, f32, f32) {
        let m = self.mean;
        (
            (m * (1.0 + self.b * v + self.c * w)) as f32,
            (m * self.d * v) as f32,
            (m * self.a) as f32,
        )
    }
}

/// One z-interpolated plane of seeded value noise with lattice spacing `S`.
struct NoisePlane<const S: usize> {
    /// Lattice points per row.
    w: usize,
    data: Vec<f32>,
    /// Smoothstep weights for the `S` positions inside a lattice cell.
    wt: [f32; S],
}

impl<const S: usize> NoisePlane<S> {
    fn new(seed: u64, nx: usize, ny: usize, z: u64) -> Self {
        let wt = std::array::from_fn(|k| {
            let t = k as f32 / S as f32;
            t * t * (3.0 - 2.0 * t)
        });
        let w = (nx - 1) / S + 2;
        let h = (ny - 1) / S + 2;
        let k = z / S as u64;
        let tz = wt[(z % S as u64) as usize];
        let mut data = Vec::with_capacity(w * h);
        for j in 0..h as u64 {
            for i in 0..w as u64 {
                let a = lattice(seed, i, j, k);
                let b = lattice(seed, i, j, k + 1);
                data.push(a + (b - a) * tz);
            }
        }
        NoisePlane { w, data, wt }
    }

    /// Adds `amp ×` this octave's noise for row `y` to `out`.
    fn add_row(&self, y: usize, amp: f32, line: &mut Vec<f32>, out: &mut [f32]) {
        let j = y / S;
        let ty = self.wt[y % S];
        let r0 = &self.data[j * self.w..(j + 1) * self.w];
        let r1 = &self.data[(j + 1) * self.w..(j + 2) * self.w];
        line.clear();
        line.extend(r0.iter().zip(r1).map(|(&a, &b)| amp * (a + (b - a) * ty)));
        for (chunk, ab) in out.chunks_mut(S).zip(line.windows(2)) {
            let (a, b) = (ab[0], ab[1]);
            for (o, &t) in chunk.iter_mut().zip(&self.wt) {
                *o += a + (b - a) * t;
            }
        }
    }
}

/// Hash of a lattice point to a value in [-1, 1).
#[inline]
fn lattice(seed: u64, i: u64, j: u64, k: u64) -> f32 {
    let mut h = (seed ^ i).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    h = (h ^ (h >> 29) ^ j).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    h = (h ^ (h >> 32) ^ k).wrapping_mul(0x1656_67B1_9E37_79F9);
    // 24 bits convert to f32 exactly.
    (mix64(h) >> 40) as f32 * (2.0 / 16_777_216.0) - 1.0
}

/// SplitMix64 finaliser: a fast, well-mixing 64-bit bijection.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// SplitMix64 generator for the seeded geometry parameters.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix64(self.0)
    }

    /// Uniform in [lo, hi), from 53 random bits (exact in f64).
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0);
        lo + (hi - lo) * u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slice(p: &Phantom, z: u64) -> Vec<u16> {
        let d = p.dims();
        let mut out = vec![0u16; (d[0] * d[1]) as usize];
        p.fill_slice_u16(z, &mut out);
        out
    }

    fn voxel(p: &Phantom, x: u64, y: u64, z: u64) -> u16 {
        slice(p, z)[(y * p.dims()[0] + x) as usize]
    }

    #[test]
    fn deterministic_per_seed() {
        let dims = [48, 40, 36];
        let (a, b, c) = (
            Phantom::new(dims, 7),
            Phantom::new(dims, 7),
            Phantom::new(dims, 8),
        );
        for z in [0, 10, 18, 35] {
            assert_eq!(slice(&a, z), slice(&b, z));
        }
        assert_ne!(slice(&a, 18), slice(&c, 18));
    }

    #[test]
    fn culling_does_not_change_output() {
        for dims in [[64, 64, 64], [37, 80, 23], [96, 64, 200], [300, 40, 90]] {
            let culled = Phantom::new(dims, 3);
            let mut full = Phantom::new(dims, 3);
            full.cull = false;
            for z in 0..dims[2] {
                assert_eq!(slice(&culled, z), slice(&full, z), "dims {dims:?} z {z}");
            }
        }
    }

    #[test]
    fn central_slice_has_all_value_ranges() {
        for dims in [[64, 64, 64], [256, 256, 113], [128, 128, 432]] {
            let p = Phantom::new(dims, 1);
            let s = slice(&p, dims[2] / 2);
            assert!(s.iter().any(|&v| v < 200), "air in {dims:?}");
            assert!(
                s.iter().any(|&v| (1000..=1150).contains(&v)),
                "soft in {dims:?}"
            );
            assert!(s.iter().any(|&v| v >= 1600), "bone in {dims:?}");
            assert!(s.iter().all(|&v| v <= 2700), "no overshoot in {dims:?}");
        }
    }

    #[test]
    fn corners_are_air() {
        let p = Phantom::new([64, 72, 80], 5);
        for (x, y, z) in [(0, 0, 0), (63, 0, 0), (0, 71, 79), (63, 71, 79)] {
            assert!(voxel(&p, x, y, z) < 200, "corner {x},{y},{z}");
        }
    }

    #[test]
    fn skull_is_closed() {
        for dims in [[64, 64, 64], [200, 180, 90], [128, 128, 432]] {
            let p = Phantom::new(dims, 11);
            let [nx, ny, nz] = dims;
            let (cx, cy, cz) = (nx / 2, ny / 2, nz / 2);
            let centre = slice(&p, cz);
            let at = |x: u64, y: u64| centre[(y * nx + x) as usize];
            // At least two bone voxels on each ray, even at 64³.
            let bone = |it: &mut dyn Iterator<Item = u16>| it.filter(|&v| v >= 1600).count();
            assert!(
                bone(&mut (cx..nx).map(|x| at(x, cy))) >= 2,
                "+x in {dims:?}"
            );
            assert!(
                bone(&mut (cy..ny).map(|y| at(cx, y))) >= 2,
                "+y in {dims:?}"
            );
            let up = bone(&mut (0..=cz).map(|z| voxel(&p, cx, cy, z)));
            assert!(up >= 2, "-z in {dims:?}");
            // The centre itself is brain.
            assert!((1000..1150).contains(&at(cx, cy)), "centre in {dims:?}");
        }
    }

    #[test]
    fn eyes_are_fluid_at_the_front() {
        let dims = [128, 128, 128];
        let p = Phantom::new(dims, 2);
        // Eye centres: x = ±0.30, y = -0.58, z = 0.12 in normalised coordinates.
        let z = (0.56 * 128.0) as u64;
        let s = slice(&p, z);
        for x in [(0.35 * 128.0) as u64, (0.65 * 128.0) as u64] {
            let v = s[(0.21 * 128.0) as usize * 128 + x as usize];
            assert!((980..1050).contains(&v), "eye at x {x}: {v}");
        }
    }

    #[test]
    fn tiny_dims_do_not_panic() {
        for dims in [[1, 1, 1], [5, 3, 2], [2, 1, 7], [0, 4, 4], [3, 0, 1]] {
            let p = Phantom::new(dims, 0);
            for z in 0..dims[2] {
                let s = slice(&p, z);
                assert_eq!(s.len() as u64, dims[0] * dims[1]);
            }
        }
    }
}
