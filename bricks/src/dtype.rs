//! Voxel data types a store can hold.

use std::fmt;
use std::str::FromStr;

/// The type of one voxel, stored little-endian.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Dtype {
    /// Unsigned 8-bit.
    U8,
    /// Unsigned 16-bit.
    U16,
    /// Signed 16-bit.
    I16,
    /// IEEE 754 single precision; NaN and infinities are rejected by the converter.
    F32,
}

impl Dtype {
    /// Bytes per voxel.
    pub fn size(self) -> usize {
        match self {
            Dtype::U8 => 1,
            Dtype::U16 | Dtype::I16 => 2,
            Dtype::F32 => 4,
        }
    }

    /// For integer types, the offset that maps every value onto 0..=65535 exactly
    /// (value = u16 + offset), so decoded bricks can be held as 16-bit integers; `None` for
    /// f32.
    pub fn narrow_offset(self) -> Option<f32> {
        match self {
            Dtype::U8 | Dtype::U16 => Some(0.0),
            Dtype::I16 => Some(-32768.0),
            Dtype::F32 => None,
        }
    }

    /// The code stored in the header.
    pub(crate) fn code(self) -> u8 {
        match self {
            Dtype::U8 => 0,
            Dtype::U16 => 1,
            Dtype::I16 => 2,
            Dtype::F32 => 3,
        }
    }

    pub(crate) fn from_code(code: u8) -> Option<Dtype> {
        Some(match code {
            0 => Dtype::U8,
            1 => Dtype::U16,
            2 => Dtype::I16,
            3 => Dtype::F32,
            _ => return None,
        })
    }

    /// The short name used on the command line (`u8`, `u16`, `i16`, `f32`).
    pub fn name(self) -> &'static str {
        match self {
            Dtype::U8 => "u8",
            Dtype::U16 => "u16",
            Dtype::I16 => "i16",
            Dtype::F32 => "f32",
        }
    }

    /// Whether values are integers (tables over integer values are exact for these).
    pub fn is_integer(self) -> bool {
        !matches!(self, Dtype::F32)
    }

    /// Reads voxel `i` of a little-endian byte buffer as f32 (exact for every type here).
    #[inline]
    pub fn read_f32(self, bytes: &[u8], i: usize) -> f32 {
        match self {
            Dtype::U8 => bytes[i] as f32,
            Dtype::U16 => u16::from_le_bytes([bytes[2 * i], bytes[2 * i + 1]]) as f32,
            Dtype::I16 => i16::from_le_bytes([bytes[2 * i], bytes[2 * i + 1]]) as f32,
            Dtype::F32 => f32::from_le_bytes([
                bytes[4 * i],
                bytes[4 * i + 1],
                bytes[4 * i + 2],
                bytes[4 * i + 3],
            ]),
        }
    }

    /// Converts a whole little-endian buffer to f32 values.
    pub fn to_f32(self, bytes: &[u8], out: &mut Vec<f32>) {
        out.clear();
        match self {
            Dtype::U8 => out.extend(bytes.iter().map(|&b| b as f32)),
            Dtype::U16 => out.extend(
                bytes
                    .chunks_exact(2)
                    .map(|c| u16::from_le_bytes([c[0], c[1]]) as f32),
            ),
            Dtype::I16 => out.extend(
                bytes
                    .chunks_exact(2)
                    .map(|c| i16::from_le_bytes([c[0], c[1]]) as f32),
            ),
            Dtype::F32 => out.extend(
                bytes
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            ),
        }
    }
}

impl fmt::Display for Dtype {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Dtype {
    type Err = String;

    /// Accepts the short names and the long ones of file names (`uint8`, `uint16`, `int16`,
    /// `float32`, `float`).
    fn from_str(s: &str) -> std::result::Result<Dtype, String> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "u8" | "uint8" | "uchar" => Dtype::U8,
            "u16" | "uint16" | "ushort" => Dtype::U16,
            "i16" | "int16" | "short" => Dtype::I16,
            "f32" | "float32" | "float" => Dtype::F32,
            other => {
                return Err(format!(
                    "unknown dtype '{other}' (expected u8, u16, i16 or f32)"
                ))
            }
        })
    }
}
