//! The part of a volume a transfer function can see: the world box of the bricks it does
//! not leave empty (each brick's value range tested as culling tests it), for framing the
//! camera on the data rather than on the whole volume's bounding sphere.

use crate::error::Result;
use crate::tf::Member;
use glam::DVec3;
use pofvol_bricks::Store;

/// The world box [lo, hi] holding every sample position of the level-0 bricks that
/// `member` leaves non-empty (`Member::empty`); `None` when every
/// brick is empty.
pub fn occupied_box(
    store: &Store,
    member: Member,
    spacing: DVec3,
) -> Result<Option<(DVec3, DVec3)>> {
    let g = store.grid();
    let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
    for id in 0..g.len() as u32 {
        let e = store.entry(id)?;
        if member.empty(e.min, e.max) {
            continue;
        }
        // The positions the brick owns (its last cell reaches the next brick's first voxel).
        let owned = g.owned_box(g.coords(id));
        for a in 0..3 {
            lo[a] = lo[a].min(owned[a].0);
            hi[a] = hi[a].max(owned[a].1);
        }
    }
    Ok((lo.x <= hi.x).then(|| (lo * spacing, hi * spacing)))
}
