//! Cameras exactly as the contract defines them: the eye direction from θ/φ, the view-up
//! rule, pixel centres, orthographic and perspective projection, and the global sample grid
//! P₀ + nΔ·dir anchored on the plane at distance R in front of the centre.

use crate::error::{Error, Result};
use crate::setting::Setting;
use glam::DVec3;
use pofvol_bricks::Wording;

/// How rays leave the image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Parallel rays; image half-height = R (the default).
    Ortho,
    /// Rays from an eye at distance R / sin(fov/2); `fov` is the vertical field of view in
    /// degrees, in (0, 180).
    Perspective {
        /// Vertical field of view, degrees.
        fov: f64,
    },
}

/// A camera for a volume of a given world box.
#[derive(Clone, Debug)]
pub struct Camera {
    /// Unit direction from the volume's centre to the eye.
    pub d: DVec3,
    /// Image right (unit).
    pub right: DVec3,
    /// Image up (unit).
    pub up: DVec3,
    /// Centre of the volume's world box.
    pub center: DVec3,
    /// Radius of the box's bounding sphere (half its diagonal).
    pub radius: f64,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Projection.
    pub projection: Projection,
    /// θ, φ in degrees, as given (or of `d`, for a camera made from a direction).
    pub angles: (f64, f64),
    /// Magnification `--zoom`; 1 (the bounding sphere just fits). Orthographic: the image
    /// half-height is R / zoom; perspective: the eye sits at R / (sin(fov/2)·zoom).
    pub zoom: f64,
}

/// One ray: where its sample grid starts (P₀, world) and its unit direction.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    /// P₀: the ray's crossing of the plane at distance R in front of the centre.
    pub origin: DVec3,
    /// Unit direction, away from the eye.
    pub dir: DVec3,
}

impl Camera {
    /// The camera of `--theta T --phi P` (degrees) for a box [0, extent], with a
    /// `width`×`height` image.
    pub fn new(
        theta: f64,
        phi: f64,
        projection: Projection,
        extent: DVec3,
        width: usize,
        height: usize,
    ) -> Result<Camera> {
        if !theta.is_finite() {
            return Err(Error::setting(
                Setting::Theta,
                format!("{theta} is not a finite angle"),
            ));
        }
        if !phi.is_finite() {
            return Err(Error::setting(
                Setting::Phi,
                format!("{phi} is not a finite angle"),
            ));
        }
        if let Projection::Perspective { fov } = projection {
            if !(fov > 0.0 && fov < 180.0) {
                return Err(Error::setting(
                    Setting::Fov,
                    format!("{fov} is not in (0, 180) degrees"),
                ));
            }
        }
        if width == 0 || height == 0 {
            return Err(Error::setting(
                Setting::Size,
                "width and height must be at least 1",
            ));
        }
        let (t, p) = (theta.to_radians(), phi.to_radians());
        let d = DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()).normalize();
        let world_up = if d.z.abs() > 0.999 {
            DVec3::Y
        } else {
            DVec3::Z
        };
        let up = (world_up - world_up.dot(d) * d).normalize();
        let right = up.cross(d).normalize();
        let center = extent * 0.5;
        // A volume of one voxel has no extent; keep the camera well defined.
        let radius = (extent.length() * 0.5).max(0.5);
        Ok(Camera {
            d,
            right,
            up,
            center,
            radius,
            width,
            height,
            projection,
            angles: (theta, phi),
            zoom: 1.0,
        })
    }

    /// The camera of `new` (same image, projection and box) looking from the unit direction
    /// `d` (centre to eye, world) with view-up `up` projected onto the image plane
    /// (a named view): θ and φ become those of `d`. `setting` is the one errors blame.
    pub fn looking_from(self, d: DVec3, up: DVec3, setting: Setting) -> Result<Camera> {
        if !(d.is_finite() && d.length() > 1e-9) {
            return Err(Error::setting(
                setting,
                "the view direction is not a direction",
            ));
        }
        let d = d.normalize();
        let theta = d.z.clamp(-1.0, 1.0).acos().to_degrees();
        let phi = d.y.atan2(d.x).to_degrees();
        Camera {
            d,
            angles: (theta, phi),
            ..self
        }
        .with_up(up, setting)
    }

    /// This camera with view-up `up` (world, `--up X Y Z`), projected onto the image plane:
    /// the image's top points as near to `up` as the view allows. An error when `up` is not
    /// a direction or is (nearly) along the view direction.
    pub fn with_up(self, up: DVec3, setting: Setting) -> Result<Camera> {
        if !(up.is_finite() && up.length() > 1e-12) {
            return Err(Error::setting(
                setting,
                "the view-up is not a direction (zero or not finite)",
            ));
        }
        let u = up.normalize();
        let along = u.dot(self.d);
        if along.abs() > 0.999 {
            return Err(Error::setting(
                setting,
                "the view-up is along the view direction; give one across it",
            ));
        }
        let up = (u - along * self.d).normalize();
        let right = up.cross(self.d).normalize();
        Ok(Camera { up, right, ..self })
    }

    /// This camera with its image mirrored left to right (the image right negated, the
    /// view direction and up kept): a camera alone cannot change handedness, so a named
    /// view of a store whose world and patient frames differ in handedness needs this to
    /// show the patient the right way round. `with_up` undoes it (it recomputes the right).
    pub fn mirrored(self) -> Camera {
        Camera {
            right: -self.right,
            ..self
        }
    }

    /// Whether the image is mirrored (`mirrored`): its right is not up × d.
    pub fn is_mirrored(&self) -> bool {
        self.right.dot(self.up.cross(self.d)) < 0.0
    }

    /// This camera magnified `zoom` times (`--zoom`, > 0; 1 is the default fit). Perspective
    /// moves the eye in, so it must stay outside the volume's bounding sphere.
    pub fn with_zoom(self, zoom: f64) -> Result<Camera> {
        if !(zoom > 0.0 && zoom.is_finite() && zoom <= 1e6) {
            return Err(Error::setting(
                Setting::Zoom,
                format!("{zoom} is not a positive factor"),
            ));
        }
        if let Projection::Perspective { fov } = self.projection {
            let most = 1.0 / (fov.to_radians() * 0.5).sin();
            if zoom >= most {
                return Err(Error::setting(
                    Setting::Zoom,
                    Wording::from(format!(
                        "{zoom} puts the eye inside the volume's bounding sphere; with "
                    ))
                    .term(Setting::Fov)
                    .text(format!(" {fov} it must be below {most:.3} (use "))
                    .term(Setting::Orthographic)
                    .text(" to zoom further)"),
                ));
            }
        }
        Ok(Camera { zoom, ..self })
    }

    /// This camera framed on the world box [lo, hi] (`--fit`: the data a TF can see)
    /// instead of the volume's bounding sphere: the centre moves to the box's, R becomes the
    /// box's half-diagonal (so P₀'s plane stays in front of it), and the zoom grows until
    /// the box's eight corners just fill the image along its tighter axis (times the zoom
    /// the camera had). Perspective: the eye comes as close as that needs, but stays
    /// outside the box's bounding sphere. The direction, up and image are kept.
    pub fn fitted_to(self, lo: DVec3, hi: DVec3) -> Result<Camera> {
        let center = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(0.5);
        let aspect = self.width as f64 / self.height as f64;
        let corners = (0..8).map(|c| {
            DVec3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            ) - center
        });
        let fit = match self.projection {
            Projection::Ortho => {
                // The half-height that holds every corner: |up| ≤ hh, |right| ≤ hh·W/H.
                let hh = corners
                    .map(|q| q.dot(self.up).abs().max(q.dot(self.right).abs() / aspect))
                    .fold(0.0, f64::max);
                radius / hh.max(radius * 1e-6)
            }
            Projection::Perspective { fov } => {
                // A corner at depth (dist − q·d) in front of the eye projects inside when
                // dist ≥ q·d + |q·up| / tan(fov/2) (and the same across, over tan·W/H).
                let (tan, sin) = (
                    (fov.to_radians() * 0.5).tan(),
                    (fov.to_radians() * 0.5).sin(),
                );
                let dist = corners
                    .map(|q| {
                        let across = q.dot(self.up).abs().max(q.dot(self.right).abs() / aspect);
                        q.dot(self.d) + across / tan
                    })
                    .fold(0.0, f64::max);
                // The eye must stay outside the box's sphere (`with_zoom`'s limit).
                let dist = dist.max(radius * (1.0 + 1e-6));
                radius / (sin * dist)
            }
        };
        Camera {
            center,
            radius,
            ..self
        }
        .with_zoom(fit * self.zoom)
    }

    /// Distance from the centre to the eye (perspective): R / (sin(fov/2)·zoom).
    fn eye_distance(&self, fov: f64) -> f64 {
        self.radius / ((fov.to_radians() * 0.5).sin() * self.zoom)
    }

    /// Image-plane half-height: R for ortho, tan(fov/2) at unit distance for perspective.
    fn half_height(&self) -> f64 {
        match self.projection {
            Projection::Ortho => self.radius / self.zoom,
            Projection::Perspective { fov } => (fov.to_radians() * 0.5).tan(),
        }
    }

    /// World length one pixel spans at `distance` from the eye (perspective; the image
    /// plane's pixel pitch for orthographic cameras, at any distance): what the level of
    /// detail compares voxels with.
    pub fn pixel_size(&self, distance: f64) -> f64 {
        let hh = self.half_height();
        let per_unit = 2.0 * hh / self.height as f64;
        match self.projection {
            Projection::Ortho => per_unit,
            Projection::Perspective { .. } => per_unit * distance,
        }
    }

    /// The eye position (perspective only).
    pub fn eye(&self) -> Option<DVec3> {
        match self.projection {
            Projection::Ortho => None,
            Projection::Perspective { fov } => Some(self.center + self.d * self.eye_distance(fov)),
        }
    }

    /// Screen offsets (right, up) of pixel centre (i + 0.5, j + 0.5).
    fn screen(&self, px: f64, py: f64) -> (f64, f64) {
        let hh = self.half_height();
        let hw = hh * self.width as f64 / self.height as f64;
        let sx = (px / self.width as f64 * 2.0 - 1.0) * hw;
        let sy = (1.0 - py / self.height as f64 * 2.0) * hh;
        (sx, sy)
    }

    /// The ray through continuous pixel position (px, py); pixel (i, j)'s centre is
    /// (i + 0.5, j + 0.5).
    pub fn ray_at(&self, px: f64, py: f64) -> Ray {
        let (sx, sy) = self.screen(px, py);
        self.ray_screen(sx, sy)
    }

    /// Screen offsets of pixel columns and rows: `ray_screen(cols[i], rows[j])` is
    /// `ray(i, j)`, bit for bit (the offsets of a column do not depend on the row).
    pub fn pixel_offsets(&self) -> (Vec<f64>, Vec<f64>) {
        let cols = (0..self.width)
            .map(|i| self.screen(i as f64 + 0.5, 0.5).0)
            .collect();
        let rows = (0..self.height)
            .map(|j| self.screen(0.5, j as f64 + 0.5).1)
            .collect();
        (cols, rows)
    }

    /// Orthographic cameras: per column offset `sx`, the part of a ray's origin that does
    /// not depend on the row, (C + d·R) + right·sx. Adding `up·sy` gives `ray_screen`'s
    /// origin bit for bit (the same operations in the same order). `None` for perspective.
    pub fn ortho_columns(&self, cols: &[f64]) -> Option<Vec<DVec3>> {
        self.eye().is_none().then(|| {
            let c = self.center + self.d * self.radius;
            cols.iter().map(|&sx| c + self.right * sx).collect()
        })
    }

    /// The ray through screen offsets (right, up) = (sx, sy).
    pub fn ray_screen(&self, sx: f64, sy: f64) -> Ray {
        match self.eye() {
            None => Ray {
                origin: self.center + self.d * self.radius + self.right * sx + self.up * sy,
                dir: -self.d,
            },
            Some(eye) => {
                let dir = (-self.d + self.right * sx + self.up * sy).normalize();
                // Distance along dir from the eye to the plane (x − C)·d = R.
                let dist = (eye - self.center).dot(self.d);
                let t0 = (dist - self.radius) / (-dir.dot(self.d));
                Ray {
                    origin: eye + dir * t0,
                    dir,
                }
            }
        }
    }

    /// The ray of pixel (i, j).
    pub fn ray(&self, i: usize, j: usize) -> Ray {
        self.ray_at(i as f64 + 0.5, j as f64 + 0.5)
    }

    /// Continuous pixel coordinates of world point `p` (inverse of `ray_at`).
    pub fn project(&self, p: DVec3) -> (f64, f64) {
        self.projector().project(p)
    }

    /// Pixels whose centres may see the world box [lo, hi]: the bounding rectangle of its
    /// projected corners, as half-open pixel ranges clipped to the image; `None` if off-screen.
    pub fn footprint(&self, lo: DVec3, hi: DVec3) -> Option<PixelRect> {
        self.projector().footprint(lo, hi)
    }

    /// This camera's projection with its constants (image half-sizes, eye) worked out once,
    /// for projecting many points: `project` and `footprint` bit for bit.
    pub fn projector(&self) -> Projector<'_> {
        let hh = self.half_height();
        Projector {
            camera: self,
            hh,
            hw: hh * self.width as f64 / self.height as f64,
            eye: self.eye(),
        }
    }

    /// The view direction a brick at world point `p` is seen along (unit, toward the eye):
    /// d for ortho, the direction to the eye for perspective.
    pub fn view_dir_at(&self, p: DVec3) -> DVec3 {
        match self.eye() {
            None => self.d,
            Some(eye) => (eye - p).normalize(),
        }
    }
}

/// A camera's projection with its per-frame constants worked out (`Camera::projector`): a
/// frame places tens of thousands of bricks, eight corners each, and the perspective
/// constants cost a sine and a tangent each time.
#[derive(Clone, Copy, Debug)]
pub struct Projector<'c> {
    camera: &'c Camera,
    /// Image-plane half-height (`Camera::half_height`).
    hh: f64,
    /// Image-plane half-width.
    hw: f64,
    /// The eye (perspective only).
    eye: Option<DVec3>,
}

impl Projector<'_> {
    /// Continuous pixel coordinates of world point `p` (`Camera::project`).
    pub fn project(&self, p: DVec3) -> (f64, f64) {
        let c = self.camera;
        let (sx, sy) = match self.eye {
            None => {
                let q = p - c.center;
                (q.dot(c.right), q.dot(c.up))
            }
            Some(eye) => {
                let q = p - eye;
                let depth = -q.dot(c.d);
                (q.dot(c.right) / depth, q.dot(c.up) / depth)
            }
        };
        self.pixel(sx, sy)
    }

    /// Continuous pixel coordinates of screen offsets (sx, sy): monotone in each, x rising
    /// with sx and y falling with sy.
    fn pixel(&self, sx: f64, sy: f64) -> (f64, f64) {
        let c = self.camera;
        (
            (sx / self.hw + 1.0) * 0.5 * c.width as f64,
            (1.0 - sy / self.hh) * 0.5 * c.height as f64,
        )
    }

    /// The footprint of the world box [lo, hi] (`Camera::footprint`).
    pub fn footprint(&self, lo: DVec3, hi: DVec3) -> Option<PixelRect> {
        let (x0, y0, x1, y1) = match self.eye {
            None if lo.is_finite() && hi.is_finite() => self.ortho_bounds(lo, hi),
            _ => self.corner_bounds(lo, hi),
        };
        let c = self.camera;
        // Pixel i's centre is i + 0.5; widen by one pixel against rounding at the edges.
        let clip = |a: f64, n: usize| a.clamp(0.0, n as f64) as usize;
        let r = PixelRect {
            x0: clip((x0 - 0.5).floor() - 1.0, c.width),
            y0: clip((y0 - 0.5).floor() - 1.0, c.height),
            x1: clip((x1 - 0.5).ceil() + 2.0, c.width),
            y1: clip((y1 - 0.5).ceil() + 2.0, c.height),
        };
        (r.x0 < r.x1 && r.y0 < r.y1).then_some(r)
    }

    /// The least and greatest pixel coordinates (x0, y0, x1, y1) of the box's eight
    /// projected corners.
    fn corner_bounds(&self, lo: DVec3, hi: DVec3) -> (f64, f64, f64, f64) {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for c in 0..8 {
            let p = DVec3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            );
            let (x, y) = self.project(p);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
        (x0, y0, x1, y1)
    }

    /// `corner_bounds` of an orthographic camera and a finite box, bit for bit, without
    /// projecting eight corners: an offset (p − C)·v is the rounded sum, in axis order, of
    /// the terms (pₐ − Cₐ)·vₐ, and rounding is monotone, so its least value over the corners
    /// is that of the corner taking each axis' least term (itself one of the eight corners,
    /// computed with the same operations), and `pixel` is monotone too. (Terms of ±0 may
    /// pick either zero: a sum's sign of zero then differs at most, which `pixel`'s + 1
    /// forgets.)
    fn ortho_bounds(&self, lo: DVec3, hi: DVec3) -> (f64, f64, f64, f64) {
        let c = self.camera;
        let (a, b) = (lo - c.center, hi - c.center);
        // The least and greatest offset along v over the box's corners.
        let range = |v: DVec3| {
            let (p, q) = (a * v, b * v);
            let (l, h) = (p.min(q), p.max(q));
            (l.x + l.y + l.z, h.x + h.y + h.z)
        };
        let (sx0, sx1) = range(c.right);
        let (sy0, sy1) = range(c.up);
        let (x0, y1) = self.pixel(sx0, sy0);
        let (x1, y0) = self.pixel(sx1, sy1);
        // As `corner_bounds` folds them (a NaN is never the least or greatest).
        (
            f64::MAX.min(x0),
            f64::MAX.min(y0),
            f64::MIN.max(x1),
            f64::MIN.max(y1),
        )
    }
}

/// A half-open rectangle of pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl PixelRect {
    /// The overlap of two rectangles, if any.
    pub fn intersect(&self, o: &PixelRect) -> Option<PixelRect> {
        let r = PixelRect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        };
        (r.x0 < r.x1 && r.y0 < r.y1).then_some(r)
    }

    /// The smallest rectangle holding both.
    pub fn union(&self, o: &PixelRect) -> PixelRect {
        PixelRect {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }

    /// Pixels inside.
    pub fn area(&self) -> usize {
        (self.x1 - self.x0) * (self.y1 - self.y0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contract_conventions() {
        let ext = DVec3::new(10.0, 20.0, 30.0);
        let c = Camera::new(90.0, 0.0, Projection::Ortho, ext, 4, 2).unwrap();
        assert!((c.d - DVec3::X).length() < 1e-12);
        assert!((c.up - DVec3::Z).length() < 1e-12);
        // right = up × d = z × x = y.
        assert!((c.right - DVec3::Y).length() < 1e-12);
        // Pixel (0,0) is top-left: left (−right) and up.
        let r = c.ray(0, 0);
        let q = r.origin - c.center;
        assert!(q.dot(c.right) < 0.0 && q.dot(c.up) > 0.0);
        assert!((q.dot(c.d) - c.radius).abs() < 1e-9);
        // Half-height R, half-width R·W/H: pixel centre 0.5 of 2 rows is at R/2.
        assert!((q.dot(c.up) - c.radius * 0.5).abs() < 1e-9);
        // Poles use +y as view-up.
        let p = Camera::new(0.0, 0.0, Projection::Ortho, ext, 4, 4).unwrap();
        assert!((p.up - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn project_inverts_ray_at_for_both_projections() {
        let ext = DVec3::new(50.0, 40.0, 30.0);
        for proj in [Projection::Ortho, Projection::Perspective { fov: 30.0 }] {
            let c = Camera::new(63.0, -141.0, proj, ext, 300, 200).unwrap();
            let r = c.ray_at(123.25, 77.5);
            let (x, y) = c.project(r.origin + r.dir * 17.0);
            assert!(
                (x - 123.25).abs() < 1e-9 && (y - 77.5).abs() < 1e-9,
                "{proj:?}"
            );
            assert!(((r.origin - c.center).dot(c.d) - c.radius).abs() < 1e-9);
        }
    }

    /// A fitted camera shows the whole box, filling the image along its tighter axis
    /// (perspective: unless the eye would have to enter the box's sphere), keeps its view
    /// direction and up, puts P₀'s plane in front of the box, and scales with --zoom.
    #[test]
    fn fitted_cameras_fill_the_image_with_the_box() {
        let ext = DVec3::new(200.0, 180.0, 400.0);
        let boxes = [
            (DVec3::new(10.0, 20.0, 300.0), DVec3::new(40.0, 45.0, 390.0)),
            (DVec3::new(60.0, 10.0, 0.0), DVec3::new(140.0, 170.0, 400.0)),
            (DVec3::new(0.0, 0.0, 0.0), DVec3::new(200.0, 180.0, 400.0)),
        ];
        for proj in [Projection::Ortho, Projection::Perspective { fov: 30.0 }] {
            for (t, p) in [(90.0, -90.0), (37.0, 211.0), (0.0, 0.0)] {
                for &(lo, hi) in &boxes {
                    let c = Camera::new(t, p, proj, ext, 320, 200).unwrap();
                    let f = c.clone().fitted_to(lo, hi).unwrap();
                    assert_eq!((f.d, f.up), (c.d, c.up));
                    let what = format!("{proj:?} ({t}, {p}) box {lo} {hi}");
                    let (x0, y0, x1, y1) = f.projector().corner_bounds(lo, hi);
                    let eps = 1e-6;
                    assert!(x0 >= -eps && y0 >= -eps, "{what}: {x0} {y0}");
                    assert!(x1 <= 320.0 + eps && y1 <= 200.0 + eps, "{what}: {x1} {y1}");
                    // The farthest corner from the image centre reaches an edge (perspective
                    // projects the near side larger, so only one side need touch).
                    let fill = (0..8)
                        .map(|k| {
                            let q = DVec3::new(
                                if k & 1 == 0 { lo.x } else { hi.x },
                                if k & 2 == 0 { lo.y } else { hi.y },
                                if k & 4 == 0 { lo.z } else { hi.z },
                            );
                            let (x, y) = f.project(q);
                            ((x - 160.0).abs() / 160.0).max((y - 100.0).abs() / 100.0)
                        })
                        .fold(0.0, f64::max);
                    let most = 1.0 / (15f64.to_radians().sin());
                    if proj == Projection::Ortho || f.zoom < 0.999 * most {
                        assert!(fill > 0.999, "{what}: fills {fill}");
                    }
                    // Every corner lies behind P₀'s plane, (x − C)·d ≤ R.
                    for k in 0..8 {
                        let q = DVec3::new(
                            if k & 1 == 0 { lo.x } else { hi.x },
                            if k & 2 == 0 { lo.y } else { hi.y },
                            if k & 4 == 0 { lo.z } else { hi.z },
                        );
                        assert!((q - f.center).dot(f.d) <= f.radius + 1e-9, "{what}");
                    }
                    if proj == Projection::Ortho {
                        let z = c.with_zoom(2.0).unwrap().fitted_to(lo, hi).unwrap();
                        assert!((z.zoom - 2.0 * f.zoom).abs() < 1e-9 * z.zoom, "{what}");
                    }
                }
            }
        }
    }

    #[test]
    fn bad_values_are_errors() {
        let ext = DVec3::ONE;
        assert!(Camera::new(f64::NAN, 0.0, Projection::Ortho, ext, 1, 1).is_err());
        assert!(Camera::new(0.0, f64::INFINITY, Projection::Ortho, ext, 1, 1).is_err());
        assert!(Camera::new(0.0, 0.0, Projection::Perspective { fov: 0.0 }, ext, 1, 1).is_err());
        assert!(Camera::new(0.0, 0.0, Projection::Ortho, ext, 0, 1).is_err());
    }

    /// The orthographic footprint takes each axis' nearer and farther face instead of eight
    /// projected corners: the same bounds bit for bit, for boxes off-centre, on screen and
    /// off, thin and flat, on axis-aligned views (zero terms) and oblique ones.
    #[test]
    fn ortho_bounds_are_the_corners_bounds_bit_for_bit() {
        let ext = DVec3::new(511.0, 511.0, 1727.0);
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let views = [
            (90.0, -90.0),
            (0.0, 0.0),
            (90.0, 0.0),
            (37.3, 211.9),
            (91.0, -89.0),
        ];
        for (t, p) in views {
            let c = Camera::new(t, p, Projection::Ortho, ext, 512, 384)
                .unwrap()
                .with_zoom(1.7)
                .unwrap();
            let pr = c.projector();
            for _ in 0..2000 {
                let lo = DVec3::new(next(), next(), next()) * ext * 1.4 - 0.2 * ext;
                let size = DVec3::new(next(), next(), next()) * 64.0;
                let hi = lo + size * DVec3::new(1.0, (next() > 0.1) as u8 as f64, 1.0);
                let (a, b) = (pr.ortho_bounds(lo, hi), pr.corner_bounds(lo, hi));
                let bits = |v: (f64, f64, f64, f64)| [v.0, v.1, v.2, v.3].map(f64::to_bits);
                assert_eq!(bits(a), bits(b), "({t}, {p}) box {lo} {hi}");
            }
        }
    }
}
