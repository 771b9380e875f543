//! The source record: what a store was converted from beyond its format byte (axes and the
//! t/c picked, the source's origin, the stored levels taken, the patient orientation), kept
//! in a trailer after the last payload (bricks/FORMAT.md, "Source record"), so a store
//! copied alone keeps all of it.
//!
//! Readers of the brick index never look at it (payloads are found through the index, and
//! the data area may hold bytes no payload covers), so stores with a record open in every
//! version-2 reader, and stores without one (byte 67 bit 0 clear) simply have none.

use crate::error::{Result, StoreError};
use crate::format::Header;
use crate::source::SourceAxes;
use serde_json::{json, Map, Value};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;

/// Last 8 bytes of a store with a record.
const MAGIC: [u8; 8] = *b"PVSOURCE";
/// Bytes after the record's JSON: its length (u32), CRC-32 (u32), the magic.
pub const TAIL_LEN: usize = 16;
/// Largest record read back (a hostile length cannot size a huge buffer).
const MAX_RECORD: u32 = 1 << 20;

/// What a store was converted from; the default says nothing (no record is written).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceRecord {
    /// The source's axes and the t/c picked (OME-Zarr); default none.
    pub axes: Option<SourceAxes>,
    /// World position of the source's voxel (0, 0, 0) along X, Y, Z: the OME-Zarr
    /// translation, DICOM's ImagePositionPatient along the row, column and slice directions;
    /// default 0, 0, 0. The store's own level 0 starts at 0 (the contract); this is the
    /// source's placement, kept for the user.
    pub origin: [f64; 3],
    /// Names of the source's stored levels that are the store's levels 0, 1, … (OME-Zarr
    /// datasets, e.g. `s0`, `s1`); default none (a single-level source).
    pub levels: Vec<String>,
    /// The voxel-to-patient (RAS+) map of NIfTI and DICOM sources, rows x, y, z as
    /// `VolumeSource::patient_axes` gives it; default none (no patient orientation).
    pub patient_axes: Option<[[f64; 3]; 3]>,
}

impl SourceRecord {
    /// Whether the record says anything (a record is written only then).
    pub fn is_empty(&self) -> bool {
        *self == SourceRecord::default()
    }

    /// The record as JSON: `axes` (list of names), `picked` (name → index), `origin`,
    /// `levels`, and `voxel_to_patient_ras` when the source has a patient orientation.
    pub fn to_json(&self) -> Value {
        let picked: Map<String, Value> = self
            .axes
            .iter()
            .flat_map(|a| a.picked.iter())
            .map(|(n, i)| (n.clone(), json!(i)))
            .collect();
        let mut v = json!({
            "axes": self.axes.as_ref().map(|a| a.names.clone()),
            "picked": picked,
            "origin": self.origin,
            "levels": self.levels,
        });
        // Absent rather than null: records without one read as they always did.
        if let Some(rows) = self.patient_axes {
            v["voxel_to_patient_ras"] = json!(rows);
        }
        v
    }

    fn from_json(v: &Value) -> Option<SourceRecord> {
        let strings = |v: &Value| -> Option<Vec<String>> {
            v.as_array()?
                .iter()
                .map(|s| s.as_str().map(str::to_string))
                .collect()
        };
        let axes = match v.get("axes")? {
            Value::Null => None,
            names => {
                let names = strings(names)?;
                // In the order of the axes, whatever order the object kept.
                let picked = v.get("picked")?.as_object()?;
                let picked = names
                    .iter()
                    .filter_map(|n| Some((n.clone(), picked.get(n)?.as_u64()?)))
                    .collect();
                Some(SourceAxes { names, picked })
            }
        };
        let o = v.get("origin")?.as_array()?;
        let origin = [0, 1, 2].map(|i| o.get(i).and_then(Value::as_f64));
        let patient_axes = match v.get("voxel_to_patient_ras") {
            None => None,
            Some(rows) => Some(serde_json::from_value::<[[f64; 3]; 3]>(rows.clone()).ok()?),
        };
        Some(SourceRecord {
            axes,
            origin: [origin[0]?, origin[1]?, origin[2]?],
            levels: strings(v.get("levels")?)?,
            patient_axes,
        })
    }

    /// The trailer: JSON, then its length, CRC-32 and the magic.
    pub(crate) fn encode(&self) -> Vec<u8> {
        let mut b = serde_json::to_vec(&self.to_json()).expect("JSON of plain values");
        let (len, crc) = (b.len() as u32, crc32fast::hash(&b));
        b.extend_from_slice(&len.to_le_bytes());
        b.extend_from_slice(&crc.to_le_bytes());
        b.extend_from_slice(&MAGIC);
        b
    }

    /// Reads the record of the store at `path` whose header is `header`: `None` when the
    /// store has none; an error naming the file when the header says it has one and the
    /// trailer is damaged.
    pub fn read(path: &Path, header: &Header) -> Result<Option<SourceRecord>> {
        if !header.source_record {
            return Ok(None);
        }
        let bad = |m: &str| StoreError::new(path, format!("source record: {m}"));
        let file = File::open(path).map_err(|e| StoreError::io(path, "cannot open", e))?;
        let end = header.file_len;
        if end < header.data_offset + TAIL_LEN as u64 {
            return Err(bad("the file is too short to hold one"));
        }
        let mut tail = [0u8; TAIL_LEN];
        file.read_exact_at(&mut tail, end - TAIL_LEN as u64)
            .map_err(|e| StoreError::io(path, "cannot read the source record", e))?;
        if tail[8..] != MAGIC {
            return Err(bad("missing (no trailer magic at the end of the file)"));
        }
        let len = u32::from_le_bytes(tail[0..4].try_into().unwrap());
        let crc = u32::from_le_bytes(tail[4..8].try_into().unwrap());
        if len > MAX_RECORD || (len as u64 + TAIL_LEN as u64) > end - header.data_offset {
            return Err(bad("its length runs outside the file"));
        }
        let mut json = vec![0u8; len as usize];
        file.read_exact_at(&mut json, end - TAIL_LEN as u64 - len as u64)
            .map_err(|e| StoreError::io(path, "cannot read the source record", e))?;
        if crc32fast::hash(&json) != crc {
            return Err(bad("checksum mismatch (the record is corrupt)"));
        }
        serde_json::from_slice::<Value>(&json)
            .ok()
            .and_then(|v| SourceRecord::from_json(&v))
            .map(Some)
            .ok_or_else(|| bad("not the JSON this build writes"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_round_trip_keeps_axis_order() {
        let r = SourceRecord {
            axes: Some(SourceAxes {
                names: ["t", "c", "z", "y", "x"].map(String::from).to_vec(),
                picked: vec![("t".into(), 1), ("c".into(), 2)],
            }),
            origin: [0.5, -3.0, 7.25],
            levels: vec!["0".into(), "1".into()],
            patient_axes: Some([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.5]]),
        };
        assert_eq!(SourceRecord::from_json(&r.to_json()), Some(r.clone()));
        let without = SourceRecord {
            patient_axes: None,
            ..r
        };
        assert!(!without
            .to_json()
            .as_object()
            .unwrap()
            .contains_key("voxel_to_patient_ras"));
        assert_eq!(SourceRecord::from_json(&without.to_json()), Some(without));
        let empty = SourceRecord::default();
        assert!(empty.is_empty());
        assert_eq!(SourceRecord::from_json(&empty.to_json()), Some(empty));
    }
}
