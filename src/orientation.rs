//! Patient orientation and the named views it gives (`--view anterior|posterior|left|right|
//! superior|inferior`): where the patient's right, anterior and superior directions point in
//! pofvol's world (voxel (i, j, k) at (i·sx, j·sy, k·sz)). Known for NIfTI (qform/sform);
//! raw volumes have none, and a named view of them is an error, never a guess.
//!
//! The store keeps it in its source record (bricks/FORMAT.md), written by `convert`; stores
//! converted before that have it in a side file, `STORE.orientation.json`, still read.

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::setting::Setting;
use glam::{DMat3, DVec3};
use pofvol_bricks::Wording;
use std::path::{Path, PathBuf};

/// The world directions (unit) of the patient's +R, +A, +S axes (NIfTI's RAS+: +x towards
/// the patient's right, +y anterior, +z superior).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation {
    /// World direction towards the patient's right.
    pub right: DVec3,
    /// World direction towards the patient's front.
    pub anterior: DVec3,
    /// World direction towards the patient's head.
    pub superior: DVec3,
}

/// A named view: where the eye is, relative to the patient.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NamedView {
    /// From the front, head up.
    Anterior,
    /// From the back, head up.
    Posterior,
    /// From the patient's left side, head up.
    Left,
    /// From the patient's right side, head up.
    Right,
    /// From above the head, the face up in the image.
    Superior,
    /// From below the feet (the radiological axial view), the face up in the image.
    Inferior,
}

impl NamedView {
    /// Every named view.
    pub const ALL: [NamedView; 6] = [
        NamedView::Anterior,
        NamedView::Posterior,
        NamedView::Left,
        NamedView::Right,
        NamedView::Superior,
        NamedView::Inferior,
    ];

    /// The view of this spelling (`name`).
    pub fn from_name(name: &str) -> Option<NamedView> {
        NamedView::ALL.into_iter().find(|v| v.name() == name)
    }

    /// The flag spelling.
    pub fn name(self) -> &'static str {
        match self {
            NamedView::Anterior => "anterior",
            NamedView::Posterior => "posterior",
            NamedView::Left => "left",
            NamedView::Right => "right",
            NamedView::Superior => "superior",
            NamedView::Inferior => "inferior",
        }
    }
}

impl Orientation {
    /// The orientation of a volume whose voxel-to-patient (RAS+) affine has the 3×3 linear
    /// part `m` (columns: the patient-space step of one voxel along i, j, k; NIfTI's sform,
    /// or the qform's rotation × pixdim × qfac) and whose spacing is `spacing`. `None` when
    /// `m` is singular or not finite.
    pub fn from_affine(m: DMat3, spacing: DVec3) -> Option<Orientation> {
        if !(m.is_finite() && m.determinant().abs() > 1e-12) {
            return None;
        }
        // A patient direction p is the voxel direction m⁻¹·p, the world direction S·m⁻¹·p.
        let to_world = DMat3::from_diagonal(spacing) * m.inverse();
        let axis = |p: DVec3| (to_world * p).try_normalize();
        Some(Orientation {
            right: axis(DVec3::X)?,
            anterior: axis(DVec3::Y)?,
            superior: axis(DVec3::Z)?,
        })
    }

    /// Whether the patient frame (R, A, S) keeps its handedness in the world: false when the
    /// voxel-to-patient affine and the spacing disagree (LAS, slices stored head first...).
    /// Patient space is right-handed like the world, so a camera placed by direction and up
    /// alone shows such a store mirrored.
    pub fn keeps_handedness(&self) -> bool {
        self.right.cross(self.anterior).dot(self.superior) > 0.0
    }

    /// The eye direction (centre to eye, world) and view-up of `view`.
    pub fn view(&self, view: NamedView) -> (DVec3, DVec3) {
        match view {
            NamedView::Anterior => (self.anterior, self.superior),
            NamedView::Posterior => (-self.anterior, self.superior),
            NamedView::Right => (self.right, self.superior),
            NamedView::Left => (-self.right, self.superior),
            NamedView::Superior => (self.superior, self.anterior),
            NamedView::Inferior => (-self.superior, self.anterior),
        }
    }
}

/// The side file that stores converted before the orientation was kept in the store had:
/// `STORE.orientation.json`, still read for them.
pub fn sidecar_path(store: &Path) -> PathBuf {
    let mut s = store.as_os_str().to_owned();
    s.push(".orientation.json");
    PathBuf::from(s)
}

/// Removes the side file of an older build beside a store just written, which would
/// otherwise be taken for the new store's (the new store keeps its own in its record).
pub fn remove_stale_sidecar(store: &Path) -> Result<()> {
    let path = sidecar_path(store);
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(Error::new(path.display(), format!("cannot remove: {e}")))
        }
        _ => Ok(()),
    }
}

/// The patient orientation of the store at `store`: the one in its source record (see
/// bricks/FORMAT.md), else, for stores converted before it was kept there, the old side
/// file's. `None` when neither has one; a damaged record or side file, or a map that
/// gives no orientation, is an error naming the file (`info`, `verify` and `--view` all
/// read it here, so they agree).
pub fn recorded(store: &Path) -> Result<Option<Orientation>> {
    let header = read_header(store)?;
    let spacing = DVec3::from_array(header.spacing);
    let record = pofvol_bricks::SourceRecord::read(store, &header)?;
    if let Some(rows) = record.and_then(|r| r.patient_axes) {
        return orientation_of(rows, spacing).map(Some).ok_or_else(|| {
            Error::new(
                store.display(),
                "the source record's patient orientation is singular (convert the store again)",
            )
        });
    }
    read_sidecar(store, spacing)
}

/// The store's header alone (the orientation needs its spacing and record flag, not its
/// indices).
fn read_header(store: &Path) -> Result<pofvol_bricks::Header> {
    use std::os::unix::fs::FileExt;
    let file = std::fs::File::open(store)
        .map_err(|e| Error::new(store.display(), format!("cannot open store: {e}")))?;
    let len = file
        .metadata()
        .map_err(|e| Error::new(store.display(), format!("cannot stat store: {e}")))?
        .len();
    let mut head = vec![0u8; pofvol_bricks::format::HEADER_LEN.min(len as usize)];
    file.read_exact_at(&mut head, 0)
        .map_err(|e| Error::new(store.display(), format!("cannot read: {e}")))?;
    pofvol_bricks::Header::decode(&head, len).map_err(|m| Error::new(store.display(), m))
}

/// The orientation of voxel-to-patient rows `rows` (`VolumeSource::patient_axes`).
fn orientation_of(rows: [[f64; 3]; 3], spacing: DVec3) -> Option<Orientation> {
    Orientation::from_affine(DMat3::from_cols_array_2d(&rows).transpose(), spacing)
}

/// The orientation in the old side file beside `store` (of spacing `spacing`), if any; a
/// damaged file is an error naming it.
fn read_sidecar(store: &Path, spacing: DVec3) -> Result<Option<Orientation>> {
    let path = sidecar_path(store);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::new(path.display(), format!("cannot read: {e}"))),
    };
    let bad = || {
        Error::new(
            path.display(),
            "not an orientation record (convert the store again)",
        )
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|_| bad())?;
    let rows: [[f64; 3]; 3] =
        serde_json::from_value(v["voxel_to_patient_ras"].clone()).map_err(|_| bad())?;
    orientation_of(rows, spacing).map(Some).ok_or_else(bad)
}

/// The camera the view flags make of `camera` (the one `--theta`/`--phi` give): `view`
/// (`--view`, default none) replaces its direction and view-up by the named view of the
/// orientation recorded beside `store` (an error when there is none), `up` (`--up`, default
/// none: the contract's rule) sets the view-up, `zoom` (`--zoom`, default 1) magnifies.
///
/// A named view shows the patient as a radiologist expects whatever the affine: anterior
/// puts the patient's left on the image's right (facing the patient), posterior on its left;
/// the left view puts the front on the image's left, the right view on its right (head up in
/// all four); superior (from above, face up) puts the patient's left on the image's left,
/// inferior (the radiological axial view) on its right. When the store's frame flips the
/// patient's handedness the image is mirrored to keep that; otherwise the camera is the one
/// direction and up give.
pub fn place_camera(
    camera: Camera,
    store: &Path,
    spacing: [f64; 3],
    view: Option<NamedView>,
    up: Option<[f64; 3]>,
    zoom: f64,
) -> Result<Camera> {
    place_camera_mirrored(camera, store, spacing, view, up, false, zoom)
}

/// [`place_camera`], the image also mirrored when `mirror` says so: a camera turned away
/// from a named view that mirrored (an interactive viewer's) keeps showing the patient the
/// same way round.
pub fn place_camera_mirrored(
    camera: Camera,
    store: &Path,
    spacing: [f64; 3],
    view: Option<NamedView>,
    up: Option<[f64; 3]>,
    mirror: bool,
    zoom: f64,
) -> Result<Camera> {
    let mut camera = camera;
    let mut mirror = mirror;
    if let Some(view) = view {
        let _ = spacing; // The store's own header gives it (`recorded`).
        let o = recorded(store)?.ok_or_else(|| {
            Error::setting_value(
                Setting::View,
                view.name(),
                Wording::from(format!(
                    "{} has no patient orientation (only NIfTI and DICOM input record one); use ",
                    store.display()
                ))
                .term(Setting::Theta)
                .text(", ")
                .term(Setting::Phi)
                .text(" and ")
                .term(Setting::Up)
                .text(" instead"),
            )
        })?;
        let (d, up) = o.view(view);
        camera = camera.looking_from(d, up, Setting::View)?;
        mirror |= !o.keeps_handedness();
    }
    if let Some(up) = up {
        camera = camera.with_up(DVec3::from_array(up), Setting::Up)?;
    }
    if mirror {
        camera = camera.mirrored();
    }
    camera.with_zoom(zoom)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_affine_maps_patient_axes_to_world_axes() {
        let o = Orientation::from_affine(
            DMat3::from_diagonal(DVec3::new(1.0, 1.0, 2.0)),
            DVec3::new(1.0, 1.0, 2.0),
        )
        .unwrap();
        assert!((o.right - DVec3::X).length() < 1e-12);
        assert!((o.anterior - DVec3::Y).length() < 1e-12);
        assert!((o.superior - DVec3::Z).length() < 1e-12);
        let (d, up) = o.view(NamedView::Anterior);
        assert_eq!((d, up), (DVec3::Y, DVec3::Z));
        let (d, up) = o.view(NamedView::Inferior);
        assert_eq!((d, up), (-DVec3::Z, DVec3::Y));
    }

    #[test]
    fn flipped_axes_follow_the_affine() {
        // LPS-stored data (i towards the left, j towards the back, k towards the head): the
        // RAS affine negates the first two columns.
        let m = DMat3::from_diagonal(DVec3::new(-0.5, -0.5, 3.0));
        let o = Orientation::from_affine(m, DVec3::new(0.5, 0.5, 3.0)).unwrap();
        assert!((o.right + DVec3::X).length() < 1e-12);
        assert!((o.anterior + DVec3::Y).length() < 1e-12);
        assert!((o.superior - DVec3::Z).length() < 1e-12);
        // Slices stored head first (k towards the feet): superior is world −z, so the
        // anterior view's up is −z.
        let m = DMat3::from_diagonal(DVec3::new(1.0, 1.0, -2.0));
        let o = Orientation::from_affine(m, DVec3::new(1.0, 1.0, 2.0)).unwrap();
        assert_eq!(o.view(NamedView::Anterior).1, -DVec3::Z);
        assert!(Orientation::from_affine(DMat3::ZERO, DVec3::ONE).is_none());
    }

    #[test]
    fn handedness_flips_with_an_odd_number_of_flipped_axes() {
        let o = |d: DVec3| Orientation::from_affine(DMat3::from_diagonal(d), DVec3::ONE).unwrap();
        assert!(o(DVec3::new(1.0, 1.0, 1.0)).keeps_handedness()); // RAS
        assert!(!o(DVec3::new(-1.0, 1.0, 1.0)).keeps_handedness()); // LAS
        assert!(o(DVec3::new(-1.0, -1.0, 1.0)).keeps_handedness()); // LPS
        assert!(!o(DVec3::new(1.0, 1.0, -1.0)).keeps_handedness()); // RAI
    }
}
