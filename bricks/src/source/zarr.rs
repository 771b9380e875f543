//! OME-Zarr images (NGFF 0.4 on Zarr v2, 0.5 on Zarr v3) and plain 3-D Zarr arrays, read
//! through the `zarrs` crate (codecs: blosc, zstd, gzip, sharding, crc32c).
//!
//! The finest multiscale level is the volume. Axes are found by name (`x`, `y`, `z`; `t` or
//! type `time`, `c` or type `channel`); a time point and a channel are picked (default 0).
//! Spacing and origin are the level's `scale` and `translation` transforms composed with the
//! multiscale's own. Chunks span several Z, so one row of chunks (all Y and X, the chunks'
//! depth in Z) is decoded at a time and handed out slice by slice: memory is one chunk row.

use super::{one_line, validate_info, SourceAxes, SourceInfo, SourceLevel, VolumeSource};
use crate::dtype::Dtype;
use crate::error::{Result, StoreError};
use crate::setting::StoreSetting;
use serde_json::{Map, Value};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use zarrs::array::{Array, ArrayBytes, ArrayShardedExt, ArraySubset};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::Group;
use zarrs::plugin::{ExtensionName, ZarrVersion};

/// Largest chunk row held, in bytes; deeper chunks are read in thinner rows (each chunk then
/// decoded more than once) so that memory stays bounded.
const MAX_ROW_BYTES: u64 = 1 << 30;

/// Largest XY plane accepted, in bytes: chunks a store does not hold read as the fill value,
/// so a lying shape would otherwise "convert" an endless empty volume.
const MAX_PLANE_BYTES: u64 = 4 << 30;

type ZarrArray = Array<FilesystemStore>;

/// Where each of the array's axes is, by role.
#[derive(Clone, Debug, PartialEq)]
struct AxisMap {
    /// Positions of the Z, Y and X axes in the array's order.
    z: usize,
    y: usize,
    x: usize,
    /// The time and channel axes, if any.
    t: Option<usize>,
    c: Option<usize>,
    /// Names of all axes, in order.
    names: Vec<String>,
}

/// An OME-Zarr image (or a plain 3-D Zarr array), streamed one chunk row at a time.
pub(crate) struct ZarrSource {
    /// The image folder, the `--t`/`--c` given and the level read, to open other levels.
    root: PathBuf,
    pick: (Option<u64>, Option<u64>),
    read: usize,
    /// The array read (the finest level, unless another was asked for), for messages.
    array_path: PathBuf,
    array: ZarrArray,
    info: SourceInfo,
    origin: [f64; 3],
    levels: Vec<SourceLevel>,
    source_axes: SourceAxes,
    /// Index along every axis for the non-spatial ones (the chosen t and c, else 0).
    fixed: Vec<u64>,
    axes: AxisMap,
    /// Chunk depth along Z, and the deepest row read at once.
    chunk_z: u64,
    row_depth: u64,
    /// The decoded row of slices [row_z0, row_z0 + row_n).
    row: Vec<u8>,
    row_z0: u64,
    row_n: u64,
    next_z: u64,
}

impl ZarrSource {
    /// Opens the image at `path` and picks time point `t` and channel `c` (default 0); the
    /// volume read is the finest level.
    pub(crate) fn open(path: &Path, t: Option<u64>, c: Option<u64>) -> Result<ZarrSource> {
        ZarrSource::open_level(path, t, c, 0)
    }

    /// As `open`, reading multiscale level `read` (0: the finest) instead.
    fn open_level(path: &Path, t: Option<u64>, c: Option<u64>, read: usize) -> Result<ZarrSource> {
        let store = Arc::new(
            FilesystemStore::new(path)
                .map_err(|e| StoreError::new(path, format!("cannot open as Zarr: {e}")))?,
        );
        let image = match Group::open(store.clone(), "/") {
            Ok(group) => Image::from_group(path, group.attributes())?,
            Err(group_err) => match Array::open(store.clone(), "/") {
                Ok(_) => Image::plain_array(),
                Err(_) => {
                    return Err(StoreError::new(
                        path,
                        one_line(&format!("not a Zarr group or array: {group_err}")),
                    ))
                }
            },
        };
        let first = &image.datasets[0];
        let array_path = path.join(&first.path);
        let array = open_array(store.clone(), &array_path, &first.path)?;
        let shape = array.shape().to_vec();
        let axes = image.axis_map(&array_path, shape.len())?;
        let dtype = zarr_dtype(&array_path, &array)?;

        let mut fixed = vec![0u64; shape.len()];
        for (setting, axis, pick, what) in [
            (StoreSetting::TimePoint, axes.t, t, "time points"),
            (StoreSetting::Channel, axes.c, c, "channels"),
        ] {
            let pick_value = pick.unwrap_or(0);
            match axis {
                Some(a) if pick_value >= shape[a] => {
                    return Err(StoreError::setting(
                        &array_path,
                        setting,
                        format!(
                            "{pick_value} is out of range: the image has {} {what} \
                             (0..={})",
                            shape[a],
                            shape[a] - 1
                        ),
                    ))
                }
                Some(a) => fixed[a] = pick_value,
                None if pick_value > 0 => {
                    return Err(StoreError::setting(
                        &array_path,
                        setting,
                        format!("{pick_value}: the image has no such axis"),
                    ))
                }
                None => {}
            }
        }
        for (i, &n) in shape.iter().enumerate() {
            let spatial = i == axes.z || i == axes.y || i == axes.x;
            if !spatial && Some(i) != axes.t && Some(i) != axes.c && n > 1 {
                return Err(StoreError::new(
                    &array_path,
                    format!(
                        "axis '{}' has {n} entries; only t and c can be picked from",
                        axes.names[i]
                    ),
                ));
            }
        }

        let mut levels: Vec<SourceLevel> = Vec::with_capacity(image.datasets.len());
        let mut arrays = Vec::with_capacity(image.datasets.len());
        for (k, ds) in image.datasets.iter().enumerate() {
            let p = path.join(&ds.path);
            let level = open_array(store.clone(), &p, &ds.path)?;
            if level.shape().len() != shape.len() {
                return Err(StoreError::new(
                    &p,
                    "level has a different number of axes than the first",
                ));
            }
            let s = level.shape();
            let (spacing, origin) = image.transform(&p, k, &axes, shape.len())?;
            let mut l = SourceLevel {
                name: ds.path.clone(),
                dims: [s[axes.x], s[axes.y], s[axes.z]],
                spacing,
                origin,
                halves: true,
            };
            if let Some(prev) = levels.last() {
                l.halves = l.halves_of(prev).is_ok();
            }
            levels.push(l);
            arrays.push(level);
        }
        let Some(array) = arrays.into_iter().nth(read) else {
            return Err(StoreError::new(
                path,
                format!("the image has no multiscale level {read}"),
            ));
        };
        let picked = &levels[read];
        let array_path = path.join(&picked.name);
        let (dims, spacing, origin) = (picked.dims, picked.spacing, picked.origin);
        let info = SourceInfo {
            dims,
            dtype: zarr_dtype(&array_path, &array)?,
            spacing,
        };
        validate_info(&array_path, &info)?;
        let plane = info.slice_bytes().unwrap_or(u64::MAX);
        if plane > MAX_PLANE_BYTES {
            return Err(StoreError::new(
                &array_path,
                format!(
                    "an XY plane of {}x{} {dtype} is {plane} bytes, more than the \
                     {MAX_PLANE_BYTES} accepted",
                    dims[0], dims[1]
                ),
            ));
        }
        if info.dtype != dtype {
            return Err(StoreError::new(
                &array_path,
                format!("level is {}, the finest level {dtype}", info.dtype),
            ));
        }
        let chunk_z = chunk_depth(&array_path, &array, axes.z)?;
        let row_depth = chunk_z.min((MAX_ROW_BYTES / plane).max(1)).min(dims[2]);

        let mut source_axes = SourceAxes {
            names: axes.names.clone(),
            picked: Vec::new(),
        };
        for (axis, name) in [(axes.t, "t"), (axes.c, "c")] {
            if let Some(a) = axis {
                source_axes.picked.push((name.to_string(), fixed[a]));
            }
        }
        Ok(ZarrSource {
            root: path.to_path_buf(),
            pick: (t, c),
            read,
            array_path,
            array,
            info,
            origin,
            levels,
            source_axes,
            fixed,
            axes,
            chunk_z,
            row_depth,
            row: Vec::new(),
            row_z0: 0,
            row_n: 0,
            next_z: 0,
        })
    }

    /// Decodes the row of slices starting at `z0`: up to the next chunk boundary, at most
    /// `row_depth` deep.
    fn load_row(&mut self, z0: u64) -> Result<()> {
        let boundary = (z0 / self.chunk_z + 1) * self.chunk_z;
        let z1 = boundary.min(z0 + self.row_depth).min(self.info.dims[2]);
        let ranges: Vec<Range<u64>> = (0..self.fixed.len())
            .map(|i| {
                if i == self.axes.z {
                    z0..z1
                } else if i == self.axes.y {
                    0..self.info.dims[1]
                } else if i == self.axes.x {
                    0..self.info.dims[0]
                } else {
                    self.fixed[i]..self.fixed[i] + 1
                }
            })
            .collect();
        self.row = Vec::new(); // free the old row before the new one is decoded
        let bytes: ArrayBytes<'static> = self
            .array
            .retrieve_array_subset(&ArraySubset::new_with_ranges(&ranges))
            .map_err(|e| {
                StoreError::new(
                    &self.array_path,
                    one_line(&format!("cannot read the chunks of z {z0}..{z1}: {e}")),
                )
            })?;
        let raw = bytes.into_fixed().map_err(|e| {
            StoreError::new(&self.array_path, one_line(&format!("not fixed-size: {e}")))
        })?;
        let want = (z1 - z0) * self.info.slice_bytes().unwrap_or(u64::MAX);
        if raw.len() as u64 != want {
            return Err(StoreError::new(
                &self.array_path,
                format!(
                    "chunks of z {z0}..{z1} decoded to {} bytes, not {want}",
                    raw.len()
                ),
            ));
        }
        self.row = raw.into_owned();
        if cfg!(target_endian = "big") && self.info.dtype.size() > 1 {
            let size = self.info.dtype.size();
            self.row.chunks_exact_mut(size).for_each(<[u8]>::reverse);
        }
        self.row_z0 = z0;
        self.row_n = z1 - z0;
        Ok(())
    }
}

impl VolumeSource for ZarrSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn format(&self) -> super::SourceFormat {
        super::SourceFormat::Zarr
    }

    fn origin(&self) -> [f64; 3] {
        self.origin
    }

    fn levels(&self) -> &[SourceLevel] {
        &self.levels
    }

    fn axes(&self) -> Option<&SourceAxes> {
        Some(&self.source_axes)
    }

    fn stored_level(&self, k: usize) -> Result<Option<Box<dyn VolumeSource>>> {
        if self.read != 0 || k == 0 || k >= self.levels.len() {
            return Ok(None);
        }
        let (t, c) = self.pick;
        Ok(Some(Box::new(ZarrSource::open_level(&self.root, t, c, k)?)))
    }

    fn read_slices(&mut self, buf: &mut [u8]) -> Result<()> {
        let slice = self.info.slice_bytes().unwrap_or(u64::MAX) as usize;
        let mut filled = 0usize;
        while filled < buf.len() {
            if self.next_z >= self.info.dims[2] {
                return Err(StoreError::new(
                    &self.array_path,
                    "read past the last slice",
                ));
            }
            if self.next_z >= self.row_z0 + self.row_n || self.next_z < self.row_z0 {
                self.load_row(self.next_z)?;
            }
            let in_row = (self.row_z0 + self.row_n - self.next_z) as usize;
            let n = in_row.min((buf.len() - filled) / slice);
            let from = (self.next_z - self.row_z0) as usize * slice;
            buf[filled..filled + n * slice].copy_from_slice(&self.row[from..from + n * slice]);
            filled += n * slice;
            self.next_z += n as u64;
        }
        Ok(())
    }
}

fn open_array(store: Arc<FilesystemStore>, path: &Path, key: &str) -> Result<ZarrArray> {
    let key = format!("/{}", key.trim_matches('/'));
    Array::open(store, &key)
        .map_err(|e| StoreError::new(path, one_line(&format!("cannot open the Zarr array: {e}"))))
}

fn zarr_dtype(path: &Path, array: &ZarrArray) -> Result<Dtype> {
    let dt = array.data_type();
    let name = dt.name(ZarrVersion::V3).map(|n| n.into_owned());
    match name.as_deref() {
        Some("uint8") => Ok(Dtype::U8),
        Some("uint16") => Ok(Dtype::U16),
        Some("int16") => Ok(Dtype::I16),
        Some("float32") => Ok(Dtype::F32),
        _ => Err(StoreError::new(
            path,
            format!("Zarr data type {dt} is not one of uint8, uint16, int16, float32"),
        )),
    }
}

/// The depth along Z of the chunks read at once: the inner chunks of a sharded array (a
/// shard's inner chunks are decoded on their own), else the chunks.
fn chunk_depth(path: &Path, array: &ZarrArray, z: usize) -> Result<u64> {
    let shape = match array.effective_subchunk_shape() {
        Some(s) => s,
        None => array
            .chunk_shape(&vec![0; array.dimensionality()])
            .map_err(|e| StoreError::new(path, one_line(&format!("bad chunk grid: {e}"))))?,
    };
    Ok(shape.get(z).map_or(1, |d| d.get()))
}

/// One multiscale level as the metadata names it.
struct Dataset {
    path: String,
    transforms: Vec<Value>,
}

/// The OME multiscale metadata this reader uses.
struct Image {
    /// Axis names and types, as written (none for a plain array).
    axes: Option<Vec<(String, String)>>,
    datasets: Vec<Dataset>,
    /// The multiscale's own transforms, applied after each level's.
    global: Vec<Value>,
}

impl Image {
    /// A plain array at the root: one level, Z Y X, spacing 1.
    fn plain_array() -> Image {
        Image {
            axes: None,
            datasets: vec![Dataset {
                path: String::new(),
                transforms: Vec::new(),
            }],
            global: Vec::new(),
        }
    }

    /// Reads `multiscales[0]` from group attributes (under `ome` in 0.5, at the top in 0.4).
    fn from_group(path: &Path, attrs: &Map<String, Value>) -> Result<Image> {
        let bad = |m: &str| StoreError::new(path, format!("OME-Zarr metadata: {m}"));
        let ms = attrs
            .get("ome")
            .and_then(|o| o.get("multiscales"))
            .or_else(|| attrs.get("multiscales"))
            .ok_or_else(|| bad("the group has no 'multiscales' (not an OME-Zarr image)"))?;
        let m = ms
            .as_array()
            .and_then(|a| a.first())
            .ok_or_else(|| bad("'multiscales' is not a non-empty list"))?;
        let axes = match m.get("axes") {
            None => None,
            Some(Value::Array(list)) => Some(
                list.iter()
                    .map(|a| match a {
                        // 0.3 wrote bare names.
                        Value::String(n) => Ok((n.clone(), String::new())),
                        Value::Object(o) => Ok((
                            o.get("name")
                                .and_then(Value::as_str)
                                .ok_or_else(|| bad("an axis has no 'name'"))?
                                .to_string(),
                            o.get("type")
                                .and_then(Value::as_str)
                                .unwrap_or("")
                                .to_string(),
                        )),
                        _ => Err(bad("'axes' entries are neither names nor objects")),
                    })
                    .collect::<Result<Vec<_>>>()?,
            ),
            Some(_) => return Err(bad("'axes' is not a list")),
        };
        let datasets = m
            .get("datasets")
            .and_then(Value::as_array)
            .filter(|d| !d.is_empty())
            .ok_or_else(|| bad("'datasets' is not a non-empty list"))?
            .iter()
            .map(|d| {
                let p = d
                    .get("path")
                    .and_then(Value::as_str)
                    .ok_or_else(|| bad("a dataset has no 'path'"))?;
                if p.split('/').any(|c| c == "..") {
                    return Err(bad("a dataset path leaves the image folder"));
                }
                Ok(Dataset {
                    path: p.to_string(),
                    transforms: transforms_of(d),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Image {
            axes,
            datasets,
            global: transforms_of(m),
        })
    }

    /// Finds the Z, Y, X, t and c axes by name (or type) for an array of `ndim` axes.
    fn axis_map(&self, path: &Path, ndim: usize) -> Result<AxisMap> {
        let axes: Vec<(String, String)> = match &self.axes {
            Some(a) => a.clone(),
            None if ndim == 3 => ["z", "y", "x"]
                .iter()
                .map(|n| (n.to_string(), "space".to_string()))
                .collect(),
            None => {
                return Err(StoreError::new(
                    path,
                    format!("a Zarr array without OME axes must be 3-D (z, y, x), not {ndim}-D"),
                ))
            }
        };
        if axes.len() != ndim {
            return Err(StoreError::new(
                path,
                format!(
                    "OME-Zarr metadata names {} axes but the array has {ndim}",
                    axes.len()
                ),
            ));
        }
        let find = |name: &str, kind: &str| {
            axes.iter().position(|(n, t)| {
                n.eq_ignore_ascii_case(name) || (!kind.is_empty() && t.eq_ignore_ascii_case(kind))
            })
        };
        let (z, y, x) = match (find("z", ""), find("y", ""), find("x", "")) {
            (Some(z), Some(y), Some(x)) => (z, y, x),
            _ => {
                return Err(StoreError::new(
                    path,
                    format!(
                        "OME-Zarr axes [{}] lack one of z, y, x (a 3-D image is needed)",
                        axes.iter()
                            .map(|a| a.0.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ))
            }
        };
        if !(z < y && y < x) {
            return Err(StoreError::new(
                path,
                "OME-Zarr spatial axes must be stored in z, y, x order",
            ));
        }
        Ok(AxisMap {
            z,
            y,
            x,
            t: find("t", "time").filter(|&i| i != z && i != y && i != x),
            c: find("c", "channel").filter(|&i| i != z && i != y && i != x),
            names: axes.into_iter().map(|a| a.0).collect(),
        })
    }

    /// Spacing and origin (X, Y, Z) of level `k`: its scale and translation, then the
    /// multiscale's (world = global(level(index))).
    fn transform(
        &self,
        path: &Path,
        k: usize,
        axes: &AxisMap,
        ndim: usize,
    ) -> Result<([f64; 3], [f64; 3])> {
        let mut scale = vec![1.0f64; ndim];
        let mut shift = vec![0.0f64; ndim];
        for list in [&self.datasets[k].transforms, &self.global] {
            for tr in list.iter() {
                let kind = tr.get("type").and_then(Value::as_str).unwrap_or("");
                let key = match kind {
                    "scale" => "scale",
                    "translation" => "translation",
                    "identity" => continue,
                    other => {
                        return Err(StoreError::new(
                            path,
                            format!("OME-Zarr transform '{other}' is not supported"),
                        ))
                    }
                };
                let v = numbers(tr.get(key))
                    .filter(|v| v.len() == ndim)
                    .ok_or_else(|| {
                        StoreError::new(
                            path,
                            format!(
                                "OME-Zarr '{key}' transform is not a list of {ndim} numbers \
                             (a 'path' to a file is not supported)"
                            ),
                        )
                    })?;
                for i in 0..ndim {
                    if key == "scale" {
                        scale[i] *= v[i];
                        shift[i] *= v[i];
                    } else {
                        shift[i] += v[i];
                    }
                }
            }
        }
        let pick = |v: &[f64]| [v[axes.x], v[axes.y], v[axes.z]];
        Ok((pick(&scale), pick(&shift)))
    }
}

fn transforms_of(v: &Value) -> Vec<Value> {
    v.get("coordinateTransformations")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default()
}

fn numbers(v: Option<&Value>) -> Option<Vec<f64>> {
    v?.as_array()?.iter().map(Value::as_f64).collect()
}
