//! The one rule for what a command may write over, checked before any work: each command
//! declares its inputs and its outputs (with their kinds), and
//!
//! - an output that names one of the inputs, or two outputs with one path, is an error;
//! - an output's extension must be one of its kind's (`--float` takes `.pfm`, `--stats`
//!   `.json`...);
//! - an existing file under an output's name is replaced only when it is of the output's
//!   kind (told by its magic bytes: PNG signature, "PF", JSON object, the store's and the POF
//!   file's magic); a brick store, POF file, TF or scan of another kind is never replaced,
//!   any other file only with `--force`.
//!
//! Standard output (`-`) and devices (`/dev/null`) are always writable.

use pofvol::error::{Error, Result};
use std::io::Read;
use std::path::{Path, PathBuf};

/// What a file holds, as far as its kind matters for overwriting it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A PNG image (also an animated PNG).
    Png,
    /// A PFM float image.
    Pfm,
    /// A JSON object (or JSON lines of objects).
    Json,
    /// A pofvol brick store.
    Store,
    /// A pofvol POF file.
    Pof,
    /// A transfer function (pofvol's JSON, or a ParaView preset).
    Tf,
    /// Raw voxel bytes: no magic to tell; any file of no known kind counts as one.
    Raw,
    /// An MP4 video.
    Mp4,
    /// A scan in a format pofvol reads (NIfTI, NRRD, TIFF, DICOM, gzip): an input only.
    Scan,
}

impl Kind {
    /// How a user calls it, in messages.
    fn noun(self) -> &'static str {
        match self {
            Kind::Png => "a PNG image",
            Kind::Pfm => "a PFM image",
            Kind::Json => "a JSON file",
            Kind::Store => "a brick store",
            Kind::Pof => "a POF file",
            Kind::Tf => "a transfer function",
            Kind::Raw => "a raw file",
            Kind::Mp4 => "an MP4 video",
            Kind::Scan => "a scan",
        }
    }

    /// Kinds that are never overwritten by an output of another kind, even with `--force`:
    /// the work of hours (stores, POFs) and the user's own files (TFs, scans).
    fn precious(self) -> bool {
        matches!(self, Kind::Store | Kind::Pof | Kind::Tf | Kind::Scan)
    }

    /// The extensions an output of this kind may have (lower case); empty: any.
    fn extensions(self) -> &'static [&'static str] {
        match self {
            Kind::Png => &["png", "apng"],
            Kind::Pfm => &["pfm"],
            Kind::Json => &["json", "jsonl", "ndjson"],
            Kind::Mp4 => &["mp4"],
            Kind::Tf => &["json"],
            Kind::Store | Kind::Pof | Kind::Raw | Kind::Scan => &[],
        }
    }
}

/// One output a command will write: its flag (for messages), path and kind.
pub struct Output<'a> {
    flag: &'a str,
    path: &'a Path,
    kind: Kind,
}

/// A command's declared inputs and outputs, checked together by `check`.
#[derive(Default)]
pub struct Plan<'a> {
    inputs: Vec<(&'a str, &'a Path)>,
    outputs: Vec<Output<'a>>,
    force: bool,
}

impl<'a> Plan<'a> {
    /// A plan; `force` (`--force`) lets an output replace a file of another kind that is not
    /// precious.
    pub fn new(force: bool) -> Plan<'a> {
        Plan {
            force,
            ..Plan::default()
        }
    }

    /// Declares an input read by the command (named by `flag`).
    pub fn input(mut self, flag: &'a str, path: &'a Path) -> Plan<'a> {
        self.inputs.push((flag, path));
        self
    }

    /// Declares an output.
    pub fn output(mut self, flag: &'a str, path: &'a Path, kind: Kind) -> Plan<'a> {
        self.outputs.push(Output { flag, path, kind });
        self
    }

    /// Declares an output when there is one.
    pub fn output_opt(self, flag: &'a str, path: Option<&'a Path>, kind: Kind) -> Plan<'a> {
        match path {
            Some(p) => self.output(flag, p, kind),
            None => self,
        }
    }

    /// Applies the rule (module doc) to every output, before any work.
    pub fn check(&self) -> Result<()> {
        for (i, o) in self.outputs.iter().enumerate() {
            if is_stream(o.path) {
                continue;
            }
            super::util::check_output(o.flag, o.path)?;
            for (flag, input) in &self.inputs {
                if same_file(o.path, input) {
                    return Err(Error::new(
                        o.path.display(),
                        format!(
                            "{} would overwrite the {flag} input; give another name",
                            o.flag
                        ),
                    ));
                }
            }
            for other in &self.outputs[..i] {
                if !is_stream(other.path) && same_file(o.path, other.path) {
                    return Err(Error::new(
                        o.path.display(),
                        format!(
                            "{} and {} name the same file; give each its own",
                            other.flag, o.flag
                        ),
                    ));
                }
            }
            check_extension(o)?;
            self.check_existing(o)?;
        }
        Ok(())
    }

    /// An existing file under `o`'s name: replaced only when of `o`'s kind (module doc).
    fn check_existing(&self, o: &Output) -> Result<()> {
        let Some(found) = sniff(o.path) else {
            return Ok(());
        };
        if found == o.kind {
            return Ok(());
        }
        // Raw bytes have no magic: a file of no known kind may be one.
        if found == Kind::Raw && matches!(o.kind, Kind::Raw | Kind::Scan) {
            return Ok(());
        }
        if found.precious() {
            return Err(Error::new(
                o.path.display(),
                format!(
                    "{}: the file is {}, not {}; it is never overwritten (give another name)",
                    o.flag,
                    found.noun(),
                    o.kind.noun()
                ),
            ));
        }
        if !self.force {
            return Err(Error::new(
                o.path.display(),
                format!(
                    "{}: the file exists and is {}, not {}; pass --force to replace it",
                    o.flag,
                    found.noun(),
                    o.kind.noun()
                ),
            ));
        }
        Ok(())
    }
}

/// Standard output or a device: nothing to clobber.
fn is_stream(path: &Path) -> bool {
    path == Path::new("-") || std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// The output's extension is one of its kind's.
fn check_extension(o: &Output) -> Result<()> {
    let allowed = o.kind.extensions();
    if allowed.is_empty() {
        return Ok(());
    }
    let ext = o
        .path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if ext.as_deref().is_some_and(|e| allowed.contains(&e)) {
        return Ok(());
    }
    Err(Error::new(
        o.path.display(),
        format!(
            "{} writes {}: give a name ending in .{}",
            o.flag,
            o.kind.noun(),
            allowed.join(" or .")
        ),
    ))
}

/// Whether `a` and `b` are one file: the same inode when both exist, else the same
/// absolute path (the folder resolved, so `./x` and `x` agree).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
    }
    match (resolved(a), resolved(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// `p` with its folder made absolute and canonical (the file itself need not exist).
fn resolved(p: &Path) -> Option<PathBuf> {
    let name = p.file_name()?;
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty());
    let dir = dir.unwrap_or(Path::new(".")).canonicalize().ok()?;
    Some(dir.join(name))
}

/// The kind of the existing regular file at `path`, by its first bytes; `None` when there
/// is no such file.
fn sniff(path: &Path) -> Option<Kind> {
    let meta = std::fs::metadata(path).ok()?;
    if !meta.is_file() {
        return None;
    }
    let mut head = [0u8; 512];
    let n = std::fs::File::open(path)
        .and_then(|mut f| read_up_to(&mut f, &mut head))
        .unwrap_or(0);
    let head = &head[..n];
    let starts = |m: &[u8]| head.starts_with(m);
    let kind = if starts(b"\x89PNG\r\n\x1a\n") {
        Kind::Png
    } else if starts(b"PF\n") || starts(b"Pf\n") || starts(b"PF ") || starts(b"Pf ") {
        Kind::Pfm
    } else if starts(b"PVBRICK\0") {
        Kind::Store
    } else if starts(b"PVPOF\0") {
        Kind::Pof
    } else if head.len() >= 8 && &head[4..8] == b"ftyp" {
        Kind::Mp4
    } else if starts(b"NRRD000")
        || starts(b"\x1f\x8b")
        || starts(b"II*\0")
        || starts(b"MM\0*")
        || starts(b"II+\0")
        || starts(b"MM\0+")
        || (head.len() >= 132 && &head[128..132] == b"DICM")
        || (head.len() >= 348 && (&head[344..348] == b"n+1\0" || &head[344..348] == b"ni1\0"))
        || (head.len() >= 8 && &head[4..8] == b"n+2\0")
    {
        Kind::Scan
    } else {
        let text = String::from_utf8_lossy(head);
        let t = text.trim_start();
        if t.starts_with('{') || t.starts_with('[') || t.starts_with('<') {
            if is_tf(path) {
                Kind::Tf
            } else if t.starts_with('{') {
                Kind::Json
            } else {
                Kind::Raw
            }
        } else {
            Kind::Raw
        }
    };
    Some(kind)
}

/// Whether `path` reads as a transfer function (pofvol's or a ParaView preset).
fn is_tf(path: &Path) -> bool {
    pofvol::tf::TfFamily::load_with_range(path, Some((0.0, 1.0))).is_ok()
        || pofvol::tf::TfFamily::load(path).is_ok()
}

/// Reads as much of `buf` as the file has.
fn read_up_to(f: &mut std::fs::File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}
