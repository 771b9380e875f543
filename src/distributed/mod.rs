//! Sort-last rendering over several processes (the paper's processors), whatever carries
//! the bytes between them (the command line uses MPI; the tests run the processes in one).
//!
//! Every process opens the same store, orders and culls the frame's bricks from the POFs
//! alone (so all compute the same visible list without talking), and casts only the
//! visible bricks it owns ([`split`]), each into a [`fragment::Fragment`] of its own: the
//! brick's partial image over its footprint, composited front to back from an empty pixel.
//! One process composites every fragment in the frame's visibility order ([`sort_last`]);
//! where a pixel's ray would have stopped (early termination) inside a fragment, the
//! fragment cannot say where, so its owner casts that brick again for those pixels from
//! the transmittance reached in front ([`fragment::Recast`]). The image then equals the
//! one-process image up to the reassociation of the compositing sums.

pub mod exchange;
pub mod fragment;
pub mod identity;
pub mod sort_last;
pub mod split;
