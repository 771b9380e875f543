//! What processes send each other in a sort-last frame: fragments (the partial image of one
//! brick, or of a group of a process's own bricks that composite together), the pixels to
//! cast again where a ray stops inside one, and what that gives; each with its byte encoding
//! (little-endian), checked on the way in.

use crate::camera::PixelRect;
use crate::composite::PixelAcc;
use crate::error::{Error, Result};

/// The partial image of a group of one process's visible bricks: the pixels of their
/// footprints composited front to back, in visibility order, from an empty pixel (colour 0,
/// transmittance 1), their own samples only, each ray stopped where its transmittance falls
/// below the frame's threshold (it then stops there in any frame). A group is composited
/// at its first brick's place: no other process's brick between its first and last lies,
/// on screen, under one of its bricks behind that one (`render::fragments`).
#[derive(Clone, Debug, PartialEq)]
pub struct Fragment {
    /// The first brick's place in the frame's visible list (visibility order): the
    /// fragment's place in the compositing.
    pub seq: u32,
    /// The places of every brick of the group, ascending (`seq` first).
    pub members: Vec<u32>,
    /// The union of their footprints.
    pub rect: PixelRect,
    /// The footprint's accumulators, row-major.
    pub acc: Vec<PixelAcc>,
}

/// A pixel whose ray stops inside fragment `seq`: its owner casts the fragment's bricks
/// again there, starting from transmittance `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recast {
    /// The fragment (its first brick in visibility order).
    pub seq: u32,
    /// The pixel.
    pub x: u32,
    pub y: u32,
    /// Transmittance in front of the brick.
    pub t: f32,
}

/// A recast pixel: its accumulator after the brick, from colour 0 and the asked
/// transmittance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recasted {
    /// What was asked.
    pub ask: Recast,
    /// The brick's colour (to add) and the transmittance after it.
    pub acc: PixelAcc,
}

/// Appends `fragments` to `out`: per fragment the count of its members, the members, its
/// rect (x0, y0, x1, y1) as u32 and the accumulators as f32 (r, g, b, t).
pub fn encode_fragments(fragments: &[Fragment], out: &mut Vec<u8>) {
    for f in fragments {
        let r = f.rect;
        debug_assert_eq!(f.members.first(), Some(&f.seq));
        out.extend_from_slice(&(f.members.len() as u32).to_le_bytes());
        for m in &f.members {
            out.extend_from_slice(&m.to_le_bytes());
        }
        for v in [r.x0 as u32, r.y0 as u32, r.x1 as u32, r.y1 as u32] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for a in &f.acc {
            for v in [a.rgb[0], a.rgb[1], a.rgb[2], a.t] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// Reads the fragments `encode_fragments` wrote; `from` names the sender in errors.
pub fn decode_fragments(mut b: &[u8], from: &str) -> Result<Vec<Fragment>> {
    let bad = |m: &str| Error::new(from, format!("malformed fragments: {m}"));
    let mut out = Vec::new();
    while !b.is_empty() {
        let [count] = take_u32s::<1>(&mut b).ok_or_else(|| bad("truncated"))?;
        if count == 0 || b.len() < count as usize * 4 {
            return Err(bad("no or truncated members"));
        }
        let (m, rest) = b.split_at(count as usize * 4);
        b = rest;
        let members: Vec<u32> = m
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        if members.windows(2).any(|w| w[0] >= w[1]) {
            return Err(bad("members not ascending"));
        }
        let [x0, y0, x1, y1] = take_u32s::<4>(&mut b).ok_or_else(|| bad("truncated"))?;
        if x1 < x0 || y1 < y0 {
            return Err(bad("inverted rectangle"));
        }
        let n = (x1 - x0) as usize * (y1 - y0) as usize;
        if b.len() < n * ACC_BYTES {
            return Err(bad("truncated pixels"));
        }
        let (px, rest) = b.split_at(n * ACC_BYTES);
        b = rest;
        out.push(Fragment {
            seq: members[0],
            members,
            rect: PixelRect {
                x0: x0 as usize,
                y0: y0 as usize,
                x1: x1 as usize,
                y1: y1 as usize,
            },
            acc: px.chunks_exact(ACC_BYTES).map(acc_of).collect(),
        });
    }
    Ok(out)
}

/// Bytes of one encoded recast request.
pub const ASK_BYTES: usize = 16;
/// Bytes of one encoded accumulator.
const ACC_BYTES: usize = 16;

/// Encodes recast requests (seq, x, y as u32, t as f32).
pub fn encode_recasts(asks: &[Recast]) -> Vec<u8> {
    let mut out = Vec::with_capacity(asks.len() * ASK_BYTES);
    for a in asks {
        for v in [a.seq, a.x, a.y, a.t.to_bits()] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Reads what `encode_recasts` wrote.
pub fn decode_recasts(b: &[u8], from: &str) -> Result<Vec<Recast>> {
    if !b.len().is_multiple_of(ASK_BYTES) {
        return Err(Error::new(from, "malformed recast requests: truncated"));
    }
    Ok(b.chunks_exact(ASK_BYTES)
        .map(|c| {
            let u = |i: usize| u32::from_le_bytes(c[i * 4..i * 4 + 4].try_into().unwrap());
            Recast {
                seq: u(0),
                x: u(1),
                y: u(2),
                t: f32::from_bits(u(3)),
            }
        })
        .collect())
}

/// Encodes recast pixels: the request, then the accumulator.
pub fn encode_recasted(done: &[Recasted]) -> Vec<u8> {
    let mut out = encode_recasts(&done.iter().map(|d| d.ask).collect::<Vec<_>>());
    for d in done {
        for v in [d.acc.rgb[0], d.acc.rgb[1], d.acc.rgb[2], d.acc.t] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Reads what `encode_recasted` wrote.
pub fn decode_recasted(b: &[u8], from: &str) -> Result<Vec<Recasted>> {
    if !b.len().is_multiple_of(ASK_BYTES + ACC_BYTES) {
        return Err(Error::new(from, "malformed recast pixels: truncated"));
    }
    let (asks, accs) = b.split_at(b.len() / (ASK_BYTES + ACC_BYTES) * ASK_BYTES);
    Ok(decode_recasts(asks, from)?
        .into_iter()
        .zip(accs.chunks_exact(ACC_BYTES).map(acc_of))
        .map(|(ask, acc)| Recasted { ask, acc })
        .collect())
}

fn take_u32s<const N: usize>(b: &mut &[u8]) -> Option<[u32; N]> {
    if b.len() < N * 4 {
        return None;
    }
    let (head, rest) = b.split_at(N * 4);
    *b = rest;
    Some(std::array::from_fn(|i| {
        u32::from_le_bytes(head[i * 4..i * 4 + 4].try_into().unwrap())
    }))
}

fn acc_of(c: &[u8]) -> PixelAcc {
    let f = |i: usize| f32::from_le_bytes(c[i * 4..i * 4 + 4].try_into().unwrap());
    PixelAcc {
        rgb: [f(0), f(1), f(2)],
        t: f(3),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings_read_back_what_they_wrote() {
        let acc = |i: u32| PixelAcc {
            rgb: [i as f32 * 0.5, -0.0, f32::MIN_POSITIVE],
            t: 1.0 / (i as f32 + 1.0),
        };
        let frags = vec![
            Fragment {
                seq: 7,
                members: vec![7, 8, 12],
                rect: PixelRect {
                    x0: 2,
                    y0: 3,
                    x1: 5,
                    y1: 5,
                },
                acc: (0..6).map(acc).collect(),
            },
            Fragment {
                seq: 13,
                members: vec![13],
                rect: PixelRect {
                    x0: 0,
                    y0: 0,
                    x1: 0,
                    y1: 4,
                },
                acc: vec![],
            },
        ];
        let mut b = Vec::new();
        encode_fragments(&frags, &mut b);
        assert_eq!(decode_fragments(&b, "test").unwrap(), frags);
        assert!(decode_fragments(&b[..b.len() - 1], "test").is_err());
        let asks = vec![Recast {
            seq: 3,
            x: 10,
            y: 11,
            t: 0.25,
        }];
        assert_eq!(decode_recasts(&encode_recasts(&asks), "t").unwrap(), asks);
        let done = vec![Recasted {
            ask: asks[0],
            acc: acc(4),
        }];
        assert_eq!(decode_recasted(&encode_recasted(&done), "t").unwrap(), done);
    }
}
