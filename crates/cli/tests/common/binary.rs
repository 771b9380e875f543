//! Running the real `pofvol` binary and reading what it writes: the helpers of the tests
//! that drive the command line.

use std::ffi::OsStr;
use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};

/// The binary, with no standard input.
pub fn pofvol() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pofvol"));
    c.stdin(Stdio::null());
    c
}

/// Runs the binary with `args` to completion.
pub fn run<S: AsRef<OsStr>>(args: &[S]) -> Output {
    pofvol()
        .args(args)
        .output()
        .expect("the pofvol binary runs")
}

/// The command line, status and stderr of a run, for assertion messages.
pub fn show<S: AsRef<OsStr>>(args: &[S], o: &Output) -> String {
    format!(
        "{:?}\nstatus {:?}\nstderr:\n{}",
        args.iter().map(|a| a.as_ref()).collect::<Vec<_>>(),
        o.status,
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs a command that must succeed; returns its output.
pub fn ok<S: AsRef<OsStr>>(args: &[S]) -> Output {
    let o = run(args);
    assert!(o.status.success(), "expected success: {}", show(args, &o));
    o
}

/// Runs a command that must fail the contract's way (exit 2, 1 to 3 non-blank lines on
/// stderr, no panic) and mention every word of `mention`; returns stderr.
pub fn fails<S: AsRef<OsStr>>(args: &[S], mention: &[&str]) -> String {
    let o = run(args);
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    let shown = show(args, &o);
    assert_eq!(o.status.code(), Some(2), "exit 2: {shown}");
    let lines: Vec<&str> = e.lines().collect();
    assert!(
        (1..=3).contains(&lines.len()) && lines.iter().all(|l| !l.trim().is_empty()),
        "1 to 3 non-blank lines: {shown}"
    );
    assert!(
        !e.contains("panicked") && !e.contains("internal error"),
        "{shown}"
    );
    for m in mention {
        assert!(e.contains(m), "stderr should mention {m:?}: {shown}");
    }
    e
}

/// A path as the `&str` an argument list takes.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("test paths are UTF-8")
}

/// Reads a PFM written by pofvol (little-endian, bottom row first) as (width, height,
/// top-row-first RGB).
pub fn read_pfm(path: &Path) -> (usize, usize, Vec<[f32; 3]>) {
    let b = fs::read(path).unwrap();
    let text = String::from_utf8_lossy(&b[..b.len().min(64)]).into_owned();
    let mut parts = text.split_whitespace();
    assert_eq!(parts.next(), Some("PF"));
    let w: usize = parts.next().unwrap().parse().unwrap();
    let h: usize = parts.next().unwrap().parse().unwrap();
    let data = &b[b.len() - w * h * 12..];
    let mut px = vec![[0f32; 3]; w * h];
    for (i, c) in data.chunks_exact(12).enumerate() {
        let (row, col) = (h - 1 - i / w, i % w);
        for (k, v) in c.chunks_exact(4).enumerate() {
            px[row * w + col][k] = f32::from_le_bytes(v.try_into().unwrap());
        }
    }
    (w, h, px)
}

/// A single-file NIfTI-1 of u8 voxels (x fastest) with unit pixdim whose sform (code 1,
/// scanner) is `srow` (rows x, y, z of the voxel-to-RAS affine).
pub fn write_nifti_u8(path: &Path, dims: [usize; 3], voxels: &[u8], srow: [[f32; 4]; 3]) {
    assert_eq!(voxels.len(), dims.iter().product::<usize>());
    let mut h = vec![0u8; 352];
    let put = |h: &mut Vec<u8>, o: usize, b: &[u8]| h[o..o + b.len()].copy_from_slice(b);
    put(&mut h, 0, &348i32.to_le_bytes());
    let dim = [
        3,
        dims[0] as i16,
        dims[1] as i16,
        dims[2] as i16,
        1,
        1,
        1,
        1,
    ];
    for (i, d) in dim.iter().enumerate() {
        put(&mut h, 40 + 2 * i, &d.to_le_bytes());
    }
    put(&mut h, 70, &2i16.to_le_bytes()); // datatype uint8
    put(&mut h, 72, &8i16.to_le_bytes()); // bitpix
    for i in 0..8 {
        put(&mut h, 76 + 4 * i, &1f32.to_le_bytes());
    }
    put(&mut h, 108, &352f32.to_le_bytes()); // vox_offset
    put(&mut h, 254, &1i16.to_le_bytes()); // sform_code
    for (r, row) in srow.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            put(&mut h, 280 + 16 * r + 4 * c, &v.to_le_bytes());
        }
    }
    put(&mut h, 344, b"n+1\0");
    h.extend_from_slice(voxels);
    fs::write(path, h).unwrap();
}
