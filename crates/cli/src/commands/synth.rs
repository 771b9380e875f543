//! `pofvol synth`: the phantom, streamed to a raw file or bricked straight into a store.

use super::output_guard::{Kind, Plan};
use super::util::progress_bar;
use crate::out::say;
use crate::values::DtypeArg;
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::synth::PhantomSource;
use pofvol_bricks::atomic::AtomicFile;
use pofvol_bricks::{ConvertOptions, Dtype, VolumeSource};
use std::io::{BufWriter, Write};
use std::path::Path;
use std::path::PathBuf;

/// `pofvol synth`.
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Output: a .raw file, or anything else for a brick store written directly.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Voxels along X Y Z.
    #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], required = true)]
    pub dims: Vec<u64>,
    /// u16 (CThead's scale) or u8 (the same divided by 16).
    #[arg(long, value_enum, ignore_case = true, default_value_t = DtypeArg::U16)]
    pub dtype: DtypeArg,
    /// Seed of the noise and small structures.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Brick edge when writing a store.
    #[arg(long, default_value_t = 16)]
    pub brick: u32,
    /// Apron voxels stored around each brick when writing a store: 2 gives `--shade` its
    /// smooth central-difference gradients (docs/GUIDE.md), at ~1.4x the decoded size of 1.
    /// [pofvol]
    #[arg(long, default_value_t = ConvertOptions::default().apron)]
    pub apron: u32,
    /// Resolution levels beside level 0 when writing a store: auto or N (0: none).
    #[arg(long, default_value = "auto")]
    pub levels: String,
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
}

/// `pofvol synth`.
pub fn synth(a: SynthArgs) -> Result<()> {
    let is_raw = a
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"));
    let kind = if is_raw { Kind::Raw } else { Kind::Store };
    Plan::new(a.force).output("-o", &a.output, kind).check()?;
    let dtype: Dtype = a.dtype.into();
    let dims = [a.dims[0], a.dims[1], a.dims[2]];
    let mut src = PhantomSource::new(dims, dtype, a.seed)?;
    let bar = progress_bar(dims[2], "synth");
    if is_raw {
        write_raw(&mut src, &a.output, &|z| bar.set_position(z))?;
    } else {
        let opts = ConvertOptions {
            brick: a.brick,
            apron: a.apron,
            levels: super::store::parse_levels(&a.levels)?,
            ..ConvertOptions::default()
        };
        let report =
            pofvol_bricks::convert(&mut src, Path::new("synth"), &a.output, &opts, &|z, _| {
                bar.set_position(z)
            })?;
        bar.finish_and_clear();
        super::store::print_levels_and_times(&report)?;
    }
    bar.finish_and_clear();
    say!(
        "{}: {}x{}x{} {} phantom (seed {})",
        a.output.display(),
        dims[0],
        dims[1],
        dims[2],
        dtype,
        a.seed
    )?;
    Ok(())
}

/// Streams the phantom to a raw file, a few slices at a time, atomically.
fn write_raw(src: &mut PhantomSource, path: &Path, progress: &dyn Fn(u64)) -> Result<()> {
    let sb = src.info().slice_bytes().unwrap_or(0) as usize;
    let dz = src.info().dims[2];
    let batch = (64usize << 20).div_ceil(sb.max(1)).clamp(1, dz as usize) as u64;
    let mut out = AtomicFile::create(path)?;
    {
        let mut w = BufWriter::with_capacity(1 << 20, out.file());
        let mut buf = Vec::new();
        let mut z = 0;
        while z < dz {
            let n = batch.min(dz - z);
            buf.resize(n as usize * sb, 0);
            src.read_slices(&mut buf)?;
            w.write_all(&buf)
                .map_err(|e| Error::new(path.display(), format!("cannot write: {e}")))?;
            z += n;
            progress(z);
        }
        w.flush()
            .map_err(|e| Error::new(path.display(), format!("cannot write: {e}")))?;
    }
    out.commit()?;
    Ok(())
}
