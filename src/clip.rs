//! The clipping box (`--clip X0 X1 Y0 Y1 Z0 Z1`, world units): what lies outside is not
//! rendered. It is applied in one place, where a brick is placed for a frame
//! (`render::Renderer::place`): the brick's owned box is trimmed to the clip box, so every
//! caster (SIMD and scalar, which own samples by that box) starts and ends its rays at the
//! box; a brick with nothing left is dropped before culling and never read; a trimmed brick
//! is marked so that POF culling credits it only its value-range floor (a POF speaks for the
//! whole brick). The reference clips its rays to the same box.
//!
//! Faces: a sample at p is kept when X0 ≤ pₓ < X1 (and so on), the far faces of the volume
//! box itself staying closed as without a clip, so that a clip face between two bricks gives
//! each sample to exactly one of them.

use crate::error::{Error, Result};
use crate::setting::Setting;
use glam::DVec3;

/// An axis-aligned box in world units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipBox {
    /// Near corner (X0, Y0, Z0).
    pub lo: DVec3,
    /// Far corner (X1, Y1, Z1).
    pub hi: DVec3,
}

/// A brick's owned box (voxel units) after clipping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Trimmed {
    pub lo: [f32; 3],
    pub hi: [f32; 3],
    pub hi_inclusive: [bool; 3],
    /// Whether any face moved (the brick is not wholly inside the clip box).
    pub clipped: bool,
}

impl ClipBox {
    /// The box of six bounds X0 X1 Y0 Y1 Z0 Z1 (world units): finite, X0 < X1, Y0 < Y1,
    /// Z0 < Z1.
    pub fn from_bounds(v: &[f64]) -> Result<ClipBox> {
        if v.len() != 6 {
            return Err(Error::setting(
                Setting::Clip,
                "takes six numbers: X0 X1 Y0 Y1 Z0 Z1",
            ));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(Error::setting(
                Setting::Clip,
                "the bounds must be finite numbers",
            ));
        }
        for (a, name) in ["X", "Y", "Z"].iter().enumerate() {
            if v[2 * a] >= v[2 * a + 1] {
                return Err(Error::setting(
                    Setting::Clip,
                    format!(
                        "{name}0 = {} is not below {name}1 = {}",
                        v[2 * a],
                        v[2 * a + 1]
                    ),
                ));
            }
        }
        Ok(ClipBox {
            lo: DVec3::new(v[0], v[2], v[4]),
            hi: DVec3::new(v[1], v[3], v[5]),
        })
    }

    /// The box in voxel units of a volume with `spacing`, as the frame's f32 boxes are.
    fn voxels(&self, spacing: DVec3) -> ([f32; 3], [f32; 3]) {
        let (lo, hi) = (self.lo / spacing, self.hi / spacing);
        (
            [lo.x as f32, lo.y as f32, lo.z as f32],
            [hi.x as f32, hi.y as f32, hi.z as f32],
        )
    }

    /// The owned box [lo, hi) (closed on the axes `hi_inclusive` marks), voxel units,
    /// trimmed to this box; `None` when nothing of it is left.
    pub(crate) fn trim(
        &self,
        spacing: DVec3,
        lo: [f32; 3],
        hi: [f32; 3],
        hi_inclusive: [bool; 3],
    ) -> Option<Trimmed> {
        let (clo, chi) = self.voxels(spacing);
        let mut t = Trimmed {
            lo,
            hi,
            hi_inclusive,
            clipped: false,
        };
        for a in 0..3 {
            if clo[a] > lo[a] {
                t.lo[a] = clo[a];
                t.clipped = true;
            }
            if chi[a] < hi[a] {
                t.hi[a] = chi[a];
                t.hi_inclusive[a] = false;
                t.clipped = true;
            }
            let empty = t.lo[a] > t.hi[a] || (t.lo[a] == t.hi[a] && !t.hi_inclusive[a]);
            if empty {
                return None;
            }
        }
        Some(t)
    }

    /// The world box [lo, hi] clipped to this box; `None` if they do not overlap.
    pub fn intersect(&self, lo: DVec3, hi: DVec3) -> Option<(DVec3, DVec3)> {
        let (l, h) = (lo.max(self.lo), hi.min(self.hi));
        (l.cmplt(h).all()).then_some((l, h))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_are_checked() {
        assert!(ClipBox::from_bounds(&[0.0, 1.0, 0.0, 1.0, 0.0, 1.0]).is_ok());
        assert!(ClipBox::from_bounds(&[0.0, 1.0, 2.0, 1.0, 0.0, 1.0]).is_err());
        assert!(ClipBox::from_bounds(&[0.0, f64::NAN, 0.0, 1.0, 0.0, 1.0]).is_err());
        assert!(ClipBox::from_bounds(&[0.0, 1.0]).is_err());
    }

    #[test]
    fn a_face_between_bricks_gives_each_sample_to_one() {
        let c = ClipBox::from_bounds(&[0.0, 8.0, 0.0, 100.0, 0.0, 100.0]).unwrap();
        let one = DVec3::ONE;
        // The brick ending at the face keeps its (exclusive) face; the next is dropped.
        let a = c.trim(one, [0.0; 3], [8.0; 3], [false; 3]).unwrap();
        assert!(!a.clipped && a.hi == [8.0; 3]);
        assert!(c
            .trim(one, [8.0, 0.0, 0.0], [16.0, 8.0, 8.0], [false; 3])
            .is_none());
        // A brick across the face is trimmed to it, exclusive there.
        let b = c
            .trim(one, [4.0, 0.0, 0.0], [12.0, 8.0, 8.0], [true; 3])
            .unwrap();
        assert!(b.clipped && b.hi[0] == 8.0 && !b.hi_inclusive[0] && b.hi_inclusive[1]);
        // World units: spacing 2 halves the voxel bound.
        let d = c
            .trim(DVec3::splat(2.0), [0.0; 3], [8.0; 3], [false; 3])
            .unwrap();
        assert!(d.clipped && d.hi[0] == 4.0 && d.hi[1] == 8.0);
    }
}
