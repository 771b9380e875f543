//! The exact oracle: bricks front to back on the whole image, a brick culled when every
//! pixel its box covers is already ≥ T opaque in the real composited image. It casts each
//! brick it keeps before testing the next, so it is sequential by definition; the caster
//! and the image it reads are the caller's (`render`), so this stage imports nothing above it.

use crate::error::Result;
use crate::frame::{FrameContext, PlacedBrick};

/// The pixels whose ray crosses brick `b` (its footprint, tight).
pub(crate) fn covered_pixels(ctx: &FrameContext, b: &PlacedBrick) -> Vec<(usize, usize)> {
    let w = ctx.camera.width;
    let mut out = Vec::new();
    for j in b.rect.y0..b.rect.y1 {
        for i in b.rect.x0..b.rect.x1 {
            if ctx
                .rays
                .get(j * w + i)
                .chord(b.place.lo, b.place.hi, ctx.delta)
                > 0.0
            {
                out.push((i, j));
            }
        }
    }
    out
}

/// The image the oracle reads and casts into.
pub(crate) trait OracleImage {
    /// Transmittance of pixel (i, j) so far.
    fn transmittance(&self, i: usize, j: usize) -> f32;
    /// Composites brick `b` (an index into the frame's bricks) into the image.
    fn cast(&mut self, b: usize) -> Result<()>;
}

/// Indices (into `ctx.bricks`) of the bricks the oracle keeps at opacity `threshold`, in
/// visibility order; each kept brick is cast into `image` before the next is tested.
pub(crate) fn exact_cull(
    ctx: &FrameContext,
    threshold: f64,
    image: &mut impl OracleImage,
) -> Result<Vec<usize>> {
    let t_opaque = (1.0 - threshold) as f32;
    let mut visible = Vec::new();
    for (bi, b) in ctx.bricks.iter().enumerate() {
        let covered = covered_pixels(ctx, b);
        if covered
            .iter()
            .all(|&(i, j)| image.transmittance(i, j) <= t_opaque)
        {
            continue;
        }
        visible.push(bi);
        image.cast(bi)?;
    }
    Ok(visible)
}
