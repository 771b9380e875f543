//! Where the frames of a camera path go (`render -o` with `--orbit`/`--path`): numbered PNGs
//! from a `%04d`-style pattern, one animated PNG, or an MP4 through an `ffmpeg` on PATH.
//! Every file appears under its name only when complete (temporary name, then rename).

use pofvol::error::{Error, Result};
use pofvol::image::Image;
use pofvol_bricks::atomic::AtomicFile;
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

/// An open destination for the frames of a run.
pub enum FrameSink {
    /// One PNG per frame, named by the pattern with the frame's index in the whole path.
    Numbered {
        /// The `-o` pattern.
        pattern: String,
    },
    /// An animated PNG.
    Apng {
        /// Where it goes.
        target: PathBuf,
        /// The temporary file, renamed into place by `finish`.
        file: AtomicFile,
        /// The encoder, writing the temporary file.
        writer: png::Writer<BufWriter<File>>,
    },
    /// Raw RGB frames piped to ffmpeg, which writes the MP4 to a temporary file.
    Mp4 {
        /// Where it goes.
        target: PathBuf,
        /// The temporary file ffmpeg writes.
        file: AtomicFile,
        /// The ffmpeg process.
        child: Child,
        /// Its standard input.
        stdin: Option<ChildStdin>,
    },
}

impl FrameSink {
    /// The sink `-o out` names for `frames` frames of `size`, played at `fps`; checks what
    /// it can (the pattern, the folder, ffmpeg on PATH) before any frame is rendered.
    pub fn open(out: &Path, frames: usize, size: (usize, usize), fps: f64) -> Result<FrameSink> {
        let name = out.to_string_lossy().into_owned();
        if name.contains('%') {
            format_pattern(&name, 0)?;
            super::util::check_output("-o", Path::new(&format_pattern(&name, 0)?))?;
            return Ok(FrameSink::Numbered { pattern: name });
        }
        super::util::check_output("-o", out)?;
        let ext = out
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        let (w, h) = (size.0 as u32, size.1 as u32);
        match ext.as_deref() {
            Some("png" | "apng") => {
                let png_err = |e: png::EncodingError| Error::new(out.display(), e.to_string());
                let mut file = AtomicFile::create(out)?;
                let handle = file
                    .file()
                    .try_clone()
                    .map_err(|e| Error::new(out.display(), format!("cannot write: {e}")))?;
                let mut enc = png::Encoder::new(BufWriter::new(handle), w, h);
                enc.set_color(png::ColorType::Rgb);
                enc.set_depth(png::BitDepth::Eight);
                enc.set_animated(frames as u32, 0).map_err(png_err)?;
                let (num, den) = frame_delay(fps);
                enc.set_frame_delay(num, den).map_err(png_err)?;
                let writer = enc.write_header().map_err(png_err)?;
                Ok(FrameSink::Apng {
                    target: out.to_path_buf(),
                    file,
                    writer,
                })
            }
            Some("mp4") => {
                let ffmpeg = find_on_path("ffmpeg").ok_or_else(|| {
                    Error::new(
                        out.display(),
                        "MP4 output needs an `ffmpeg` on PATH and none was found \
                         (write numbered PNGs with a %04d pattern, or an animated .png)",
                    )
                })?;
                let file = AtomicFile::create(out)?;
                let mut child = Command::new(ffmpeg)
                    .args(["-hide_banner", "-loglevel", "error", "-nostdin", "-y"])
                    .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
                    .args(["-video_size", &format!("{w}x{h}")])
                    .args(["-framerate", &fps.to_string(), "-i", "-"])
                    // yuv420p (what players expect) needs even sizes.
                    .args([
                        "-vf",
                        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                        "-pix_fmt",
                        "yuv420p",
                    ])
                    .args(["-f", "mp4"])
                    .arg(file.temp_path())
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .map_err(|e| Error::new(out.display(), format!("cannot run ffmpeg: {e}")))?;
                let stdin = child.stdin.take();
                Ok(FrameSink::Mp4 {
                    target: out.to_path_buf(),
                    file,
                    child,
                    stdin,
                })
            }
            _ => Err(Error::new(
                out.display(),
                "-o with --orbit/--path: give a pattern such as frames/%04d.png, \
                 an animated .png/.apng or an .mp4",
            )),
        }
    }

    /// Adds frame `index` (its number in the whole path).
    pub fn push(&mut self, index: usize, image: &Image) -> Result<()> {
        match self {
            FrameSink::Numbered { pattern } => {
                image.write_png(Path::new(&format_pattern(pattern, index)?))?;
            }
            FrameSink::Apng { target, writer, .. } => writer
                .write_image_data(&image.rgb8())
                .map_err(|e| Error::new(target.display(), e.to_string()))?,
            FrameSink::Mp4 {
                target,
                stdin,
                child,
                ..
            } => {
                let pipe = stdin.as_mut().expect("stdin is open until finish");
                if pipe.write_all(&image.rgb8()).is_err() {
                    // ffmpeg stopped reading: its own message says why.
                    let why = ffmpeg_error(child);
                    return Err(Error::new(
                        target.display(),
                        format!("ffmpeg failed: {why}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Gives up: stops ffmpeg (before its output can reappear) and removes the temporary.
    pub fn abort(self) {
        if let FrameSink::Mp4 {
            file,
            mut child,
            stdin,
            ..
        } = self
        {
            drop(stdin);
            let _ = child.kill();
            let _ = child.wait();
            drop(file);
        }
    }

    /// Completes the output and moves it into place.
    pub fn finish(self) -> Result<()> {
        match self {
            FrameSink::Numbered { .. } => Ok(()),
            FrameSink::Apng {
                target,
                file,
                writer,
            } => {
                writer
                    .finish()
                    .map_err(|e| Error::new(target.display(), e.to_string()))?;
                Ok(file.commit()?)
            }
            FrameSink::Mp4 {
                target,
                file,
                mut child,
                stdin,
            } => {
                drop(stdin);
                let status = child
                    .wait()
                    .map_err(|e| Error::new(target.display(), format!("ffmpeg: {e}")))?;
                if !status.success() {
                    let why = ffmpeg_error(&mut child);
                    return Err(Error::new(
                        target.display(),
                        format!("ffmpeg failed: {why}"),
                    ));
                }
                Ok(file.commit()?)
            }
        }
    }
}

/// ffmpeg's last line of complaint (after waiting for it to end).
fn ffmpeg_error(child: &mut Child) -> String {
    let _ = child.wait();
    let mut text = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut text);
    }
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("it exited without a message")
        .trim()
        .to_string()
}

/// The APNG frame delay of `fps` as a fraction of seconds.
fn frame_delay(fps: f64) -> (u16, u16) {
    if fps.fract() == 0.0 && (1.0..=65535.0).contains(&fps) {
        (1, fps as u16)
    } else {
        ((1000.0 / fps).round().clamp(1.0, 65535.0) as u16, 1000)
    }
}

/// `pattern` with its one `%d`, `%Nd` or `%0Nd` field replaced by `index`.
pub fn format_pattern(pattern: &str, index: usize) -> Result<String> {
    let bad = || {
        Error::new(
            pattern,
            "-o: a frame pattern needs exactly one %d-style field (such as %04d)",
        )
    };
    let start = pattern.find('%').ok_or_else(bad)?;
    let rest = &pattern[start + 1..];
    let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
    if rest.as_bytes().get(digits) != Some(&b'd') {
        return Err(bad());
    }
    let tail = &rest[digits + 1..];
    if tail.contains('%') {
        return Err(bad());
    }
    let spec = &rest[..digits];
    let width: usize = if spec.is_empty() {
        0
    } else {
        spec.parse().map_err(|_| bad())?
    };
    if width > 20 {
        return Err(bad());
    }
    let num = if spec.starts_with('0') {
        format!("{index:0width$}")
    } else {
        format!("{index:width$}")
    };
    Ok(format!("{}{num}{tail}", &pattern[..start]))
}

/// The first executable `name` in PATH's folders.
fn find_on_path(name: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| {
            std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns() {
        assert_eq!(format_pattern("f/%04d.png", 7).unwrap(), "f/0007.png");
        assert_eq!(format_pattern("%d.png", 12).unwrap(), "12.png");
        assert_eq!(format_pattern("a%3d", 5).unwrap(), "a  5");
        for bad in ["%s.png", "%04d_%04d.png", "x%"] {
            assert!(format_pattern(bad, 0).is_err(), "{bad}");
        }
    }
}
