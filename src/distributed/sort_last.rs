//! Compositing the fragments of every process in the frame's visibility order, per pixel,
//! with early ray termination where the one-process frame has it.
//!
//! A fragment carries its bricks' colour C and transmittance T from an empty pixel; over a
//! pixel at (c, t), front to back, it gives (c + t·C, t·T), the one-process sums
//! reassociated. One process stops a ray at the first sample after which t < 1/256; a
//! fragment cannot say where that is inside it, so when t·T falls below 1/256 the pixel
//! waits there and its owner casts the fragment's bricks again for it from t (`Recast`); the
//! pixel then goes on after that fragment (in a next pass, should the recast leave it running).

use super::fragment::{Fragment, Recast, Recasted};
use crate::composite::{PixelAcc, TERMINATE_BELOW};
use crate::image::Image;
use rayon::prelude::*;

/// Rows composited by one task.
const BAND: usize = 16;

/// The image being composited from fragments.
pub struct SortLast {
    width: usize,
    height: usize,
    acc: Vec<PixelAcc>,
    /// Per pixel, the first fragment (seq) it has still to take.
    from: Vec<u32>,
    /// Per pixel, whether it waits for a recast.
    waiting: Vec<bool>,
}

impl SortLast {
    /// An empty image of `width` × `height`.
    pub fn new(width: usize, height: usize) -> SortLast {
        let n = width * height;
        SortLast {
            width,
            height,
            acc: vec![PixelAcc::default(); n],
            from: vec![0; n],
            waiting: vec![false; n],
        }
    }

    /// Composites `fragments` (sorted by seq: visibility order) into every pixel not
    /// waiting, each from the first fragment it has not taken; returns the pixels whose ray
    /// stops inside a fragment, which then wait (in row-major order, the same every run).
    pub fn pass(&mut self, fragments: &[&Fragment]) -> Vec<Recast> {
        debug_assert!(fragments.windows(2).all(|w| w[0].seq < w[1].seq));
        let w = self.width;
        let bands: Vec<Vec<Recast>> = self
            .acc
            .par_chunks_mut(w * BAND)
            .zip(self.from.par_chunks_mut(w * BAND))
            .zip(self.waiting.par_chunks_mut(w * BAND))
            .enumerate()
            .map(|(band, ((acc, from), waiting))| {
                let (y0, y1) = (band * BAND, (band * BAND + acc.len() / w).min(self.height));
                let mut asks = Vec::new();
                for f in fragments {
                    let r = f.rect;
                    let (fy0, fy1) = (r.y0.max(y0), r.y1.min(y1));
                    let fw = r.x1 - r.x0;
                    for y in fy0..fy1 {
                        for x in r.x0..r.x1 {
                            let p = (y - y0) * w + x;
                            let a = &mut acc[p];
                            if waiting[p] || a.done() || f.seq < from[p] {
                                continue;
                            }
                            let b = f.acc[(y - r.y0) * fw + (x - r.x0)];
                            let t = a.t * b.t;
                            if t >= TERMINATE_BELOW {
                                for c in 0..3 {
                                    a.rgb[c] += a.t * b.rgb[c];
                                }
                                a.t = t;
                                from[p] = f.seq + 1;
                            } else {
                                waiting[p] = true;
                                asks.push(Recast {
                                    seq: f.seq,
                                    x: x as u32,
                                    y: y as u32,
                                    t: a.t,
                                });
                            }
                        }
                    }
                }
                asks.sort_unstable_by_key(|a| (a.y, a.x));
                asks
            })
            .collect();
        bands.concat()
    }

    /// Takes the recast pixels: colour added, transmittance replaced, each going on after
    /// the fragment it waited at.
    pub fn resolve(&mut self, done: &[Recasted]) {
        for d in done {
            let p = d.ask.y as usize * self.width + d.ask.x as usize;
            let a = &mut self.acc[p];
            for c in 0..3 {
                a.rgb[c] += d.acc.rgb[c];
            }
            a.t = d.acc.t;
            self.from[p] = d.ask.seq + 1;
            self.waiting[p] = false;
        }
    }

    /// Whether every pixel of `r` has stopped (early termination): a brick there adds
    /// nothing, whoever casts it.
    pub fn all_done(&self, r: crate::camera::PixelRect) -> bool {
        (r.y0..r.y1).all(|y| {
            self.acc[y * self.width + r.x0..y * self.width + r.x1]
                .iter()
                .all(PixelAcc::done)
        })
    }

    /// The image (premultiplied colour, alpha = 1 − transmittance), as a frame's.
    pub fn image(&self) -> Image {
        Image {
            width: self.width,
            height: self.height,
            pixels: self
                .acc
                .iter()
                .map(|a| [a.rgb[0], a.rgb[1], a.rgb[2], 1.0 - a.t])
                .collect(),
        }
    }
}
