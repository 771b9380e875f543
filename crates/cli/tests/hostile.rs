//! Hostile input and faults: every bad file, corrupt store or bad flag must end
//! with exit status 2, one non-empty line on stderr naming what is wrong (two for `verify`:
//! the first bad brick, then the count), no panic,
//! and no file left under the requested output name. Also: a convert killed half-way leaves
//! nothing under its target name, and convert → export gives back the input byte for byte.
//!
//! Everything is driven through the real binary, as a user would; test data is generated
//! here with a tiny xorshift RNG so no extra dependencies are needed.

mod common;

use common::binary::{ok, pofvol, run};

use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------

/// Offsets inside the 128-byte store header (see bricks/src/format.rs).
const H_VERSION: usize = 8;
const H_DIMS: usize = 16;
const H_DTYPE: usize = 64;
const H_INDEX_CRC: usize = 76;
const H_BRICK_COUNT: usize = 80;
const H_INDEX_OFFSET: usize = 88;
const H_DATA_OFFSET: usize = 96;
const H_FILE_LEN: usize = 104;
const H_CRC: usize = 124;
const HEADER_LEN: usize = 128;
/// One index entry: offset u64, len u32, crc u32, min f32, max f32.
const ENTRY_LEN: usize = 24;

/// Xorshift64: a tiny deterministic RNG for test data.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1)
    }
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// Runs a command that must fail the contract's way: exit status exactly 2, 1 to 3
/// non-empty stderr lines, no panic text, and `output` (if any) not created. Every word of
/// `mention` must appear in stderr (case-insensitive), so the failure is the intended one.
/// Returns stderr.
fn fails<S: AsRef<OsStr>>(args: &[S], output: Option<&Path>, mention: &[&str]) -> String {
    let (stderr, shown) = fails_loosely(args, output, mention);
    let lines: Vec<&str> = stderr.lines().collect();
    // One line, as README.md and the contract say; `verify` puts the first bad brick on a
    // line of its own before the summary.
    let most = if args.first().is_some_and(|a| a.as_ref() == "verify") {
        2
    } else {
        1
    };
    assert!(
        !lines.is_empty() && lines.len() <= most,
        "stderr must have 1..={most} lines: {shown}"
    );
    assert!(
        lines.iter().all(|l| !l.trim().is_empty()),
        "stderr lines must not be blank: {shown}"
    );
    stderr
}

/// `fails` without the line-count rule: exit status 2, non-empty stderr, no panic, no
/// output, the mentions. Used where the binary is known to print more than three lines
/// (clap's own usage errors, `verify` listing many bricks) and the strict check is an
/// ignored test of its own. Returns (stderr, a description for assertion messages).
fn fails_loosely<S: AsRef<OsStr>>(
    args: &[S],
    output: Option<&Path>,
    mention: &[&str],
) -> (String, String) {
    if let Some(o) = output {
        assert!(
            !o.exists(),
            "test bug: {} exists before the run",
            o.display()
        );
    }
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let shown = format!(
        "{:?}\nstatus {:?}\nstderr:\n{stderr}",
        args.iter().map(|a| a.as_ref()).collect::<Vec<_>>(),
        out.status
    );
    assert_eq!(out.status.code(), Some(2), "exit status must be 2: {shown}");
    assert!(!stderr.trim().is_empty(), "stderr must say why: {shown}");
    let lower = stderr.to_lowercase();
    assert!(
        !lower.contains("panicked") && !lower.contains("internal error"),
        "no panic: {shown}"
    );
    for m in mention {
        assert!(
            lower.contains(&m.to_lowercase()),
            "stderr should mention {m:?}: {shown}"
        );
    }
    if let Some(o) = output {
        assert!(
            !o.exists(),
            "{} must not exist after a failed run: {shown}",
            o.display()
        );
    }
    (stderr, shown)
}

fn p(path: &Path) -> &OsStr {
    path.as_os_str()
}

/// Voxel bytes of `n` values of `dtype` drawn from `rng` (f32: finite, mixed magnitudes).
fn random_voxels(rng: &mut Rng, dtype: &str, n: usize) -> Vec<u8> {
    match dtype {
        "u8" | "u16" | "i16" => {
            let s = if dtype == "u8" { 1 } else { 2 };
            rng.bytes(n * s)
        }
        "f32" => {
            let mut b = Vec::with_capacity(4 * n);
            for _ in 0..n {
                let v = loop {
                    let v = f32::from_bits(rng.next() as u32);
                    if v.is_finite() {
                        break v;
                    }
                };
                b.extend_from_slice(&v.to_le_bytes());
            }
            b
        }
        _ => unreachable!("test dtype {dtype}"),
    }
}

/// Writes a raw volume and converts it into a store; returns (raw path, store path).
fn make_store(
    dir: &Path,
    name: &str,
    dims: [u64; 3],
    dtype: &str,
    brick: u32,
    seed: u64,
) -> (PathBuf, PathBuf) {
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let raw = dir.join(format!("{name}.raw"));
    fs::write(&raw, random_voxels(&mut Rng::new(seed), dtype, n)).unwrap();
    let store = dir.join(format!("{name}.store"));
    let d = dims.map(|x| x.to_string());
    ok(&[
        OsStr::new("convert"),
        p(&raw),
        OsStr::new("-o"),
        p(&store),
        OsStr::new("--dims"),
        OsStr::new(&d[0]),
        OsStr::new(&d[1]),
        OsStr::new(&d[2]),
        OsStr::new("--dtype"),
        OsStr::new(dtype),
        OsStr::new("--brick"),
        OsStr::new(&brick.to_string()),
    ]);
    (raw, store)
}

/// A small valid u8 store with several bricks (40x24x20, brick 16 → 3x2x2 = 12 bricks),
/// smooth so that a TF sees something, with some noise so payloads are not trivial.
fn small_store(dir: &Path) -> PathBuf {
    let dims = [40u64, 24, 20];
    let mut rng = Rng::new(7);
    let mut bytes = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                bytes.push(((x * 3 + y * 2 + z * 5) as u8).wrapping_add((rng.next() % 4) as u8));
            }
        }
    }
    let raw = dir.join("small_40x24x20_uint8.raw");
    fs::write(&raw, bytes).unwrap();
    let store = dir.join("small.store");
    ok(&[OsStr::new("convert"), p(&raw), OsStr::new("-o"), p(&store)]);
    store
}

/// A valid two-basis TF for u8 data.
const GOOD_TF: &str = r#"{ "bases": [
    { "name": "low", "opacity": [[10, 0.0], [60, 0.1], [120, 0.0]],
      "color": [[10, 0.9, 0.6, 0.5], [120, 0.9, 0.6, 0.5]] },
    { "name": "high", "opacity": [[120, 0.0], [200, 0.5], [255, 0.5]],
      "color": [[120, 1.0, 1.0, 0.95], [255, 1.0, 1.0, 0.95]] } ],
  "weights": [1.0, 0.5] }"#;

fn write_tf(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    fs::write(&path, text).unwrap();
    path
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}

fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().unwrap())
}

fn put_u32(b: &mut [u8], o: usize, v: u32) {
    b[o..o + 4].copy_from_slice(&v.to_le_bytes());
}

fn put_u64(b: &mut [u8], o: usize, v: u64) {
    b[o..o + 8].copy_from_slice(&v.to_le_bytes());
}

/// Recomputes the header CRC-32 (over bytes 0..124), so that a patched field is what the
/// reader sees rather than a checksum mismatch.
fn fix_header_crc(b: &mut [u8]) {
    let crc = crc32fast::hash(&b[..H_CRC]);
    put_u32(b, H_CRC, crc);
}

/// Recomputes the index CRC (stored in the header) and then the header CRC.
fn fix_index_crc(b: &mut [u8]) {
    let data_offset = u64_at(b, H_DATA_OFFSET) as usize;
    let crc = crc32fast::hash(&b[HEADER_LEN..data_offset]);
    put_u32(b, H_INDEX_CRC, crc);
    fix_header_crc(b);
}

fn entry_at(id: usize) -> usize {
    HEADER_LEN + id * ENTRY_LEN
}

/// The commands that open a store, each with the output it would write (if any).
fn store_readers(dir: &Path, store: &Path, tf: &Path) -> Vec<(Vec<std::ffi::OsString>, PathBuf)> {
    let exported = dir.join("exported.raw");
    let png = dir.join("image.png");
    let none = dir.join("no-output-expected");
    let s = store.as_os_str().to_owned();
    vec![
        (vec!["info".into(), s.clone()], none.clone()),
        (
            vec!["info".into(), s.clone(), "--json".into()],
            none.clone(),
        ),
        (vec!["verify".into(), s.clone()], none),
        (
            vec![
                "export".into(),
                s.clone(),
                "-o".into(),
                exported.clone().into(),
            ],
            exported,
        ),
        (
            vec![
                "render".into(),
                s,
                "--tf".into(),
                tf.as_os_str().to_owned(),
                "--size".into(),
                "16x16".into(),
                "--threads".into(),
                "1".into(),
                // Full resolution, where the faults these tests plant lie: a tiny image
                // draws a coarse level, and a level's payloads are checked for overlaps
                // on its first use (the index's checksum and entries at open).
                "--lod".into(),
                "0".into(),
                "-o".into(),
                png.clone().into(),
            ],
            png,
        ),
    ]
}

/// Writes `bytes` as a store and checks that every command that opens it fails the
/// contract's way, naming the store and mentioning `mention`.
fn assert_store_rejected(dir: &Path, name: &str, bytes: &[u8], mention: &[&str]) {
    let store = dir.join(name);
    fs::write(&store, bytes).unwrap();
    let tf = write_tf(dir, "good.json", GOOD_TF);
    let mut words = vec![name];
    words.extend_from_slice(mention);
    for (args, out) in store_readers(dir, &store, &tf) {
        fails(&args, Some(&out), &words);
    }
}

// ---------------------------------------------------------------------------------------
// Missing and short inputs, overflowing dims, NaN in float volumes
// ---------------------------------------------------------------------------------------

#[test]
fn missing_input_files_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let missing = d.join("missing_8x8x8_uint8.raw");
    let out = d.join("out.store");
    fails(
        &[
            OsStr::new("convert"),
            p(&missing),
            OsStr::new("-o"),
            p(&out),
        ],
        Some(&out),
        &["missing_8x8x8_uint8.raw"],
    );
    for ext in ["nrrd", "nii", "nii.gz", "raw.gz"] {
        let m = d.join(format!("missing.{ext}"));
        fails(
            &[
                OsStr::new("convert"),
                p(&m),
                OsStr::new("-o"),
                p(&out),
                OsStr::new("--dims"),
                OsStr::new("8"),
                OsStr::new("8"),
                OsStr::new("8"),
                OsStr::new("--dtype"),
                OsStr::new("u8"),
            ],
            Some(&out),
            &["missing."],
        );
    }
    let tf = write_tf(d, "good.json", GOOD_TF);
    let no_store = d.join("no.store");
    for (args, o) in store_readers(d, &no_store, &tf) {
        fails(&args, Some(&o), &["no.store"]);
    }
    // A good store with a TF file that does not exist.
    let store = small_store(d);
    let png = d.join("img.png");
    let no_tf = d.join("no-tf.json");
    fails(
        &[
            OsStr::new("render"),
            p(&store),
            OsStr::new("--tf"),
            p(&no_tf),
            OsStr::new("-o"),
            p(&png),
        ],
        Some(&png),
        &["no-tf.json"],
    );
    fails(
        &[OsStr::new("pof"), p(&store), OsStr::new("--tf"), p(&no_tf)],
        Some(&pof_path(&store)),
        &["no-tf.json"],
    );
}

fn pof_path(store: &Path) -> PathBuf {
    let mut s = store.as_os_str().to_owned();
    s.push(".pof");
    PathBuf::from(s)
}

#[test]
fn raw_file_too_short_or_too_long_for_its_dims_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out.store");
    // Named dims say 10x10x10 u16 = 2000 bytes; give 1999, 1000, 0, and 2001.
    for len in [1999usize, 1000, 0, 2001] {
        let raw = d.join("short_10x10x10_uint16.raw");
        fs::write(&raw, Rng::new(len as u64).bytes(len)).unwrap();
        fails(
            &[OsStr::new("convert"), p(&raw), OsStr::new("-o"), p(&out)],
            Some(&out),
            &["short_10x10x10_uint16.raw"],
        );
    }
    // The same with dims from flags.
    let raw = d.join("plain.raw");
    fs::write(&raw, [0u8; 511]).unwrap();
    fails(
        &[
            OsStr::new("convert"),
            p(&raw),
            OsStr::new("-o"),
            p(&out),
            OsStr::new("--dims"),
            OsStr::new("8"),
            OsStr::new("8"),
            OsStr::new("8"),
            OsStr::new("--dtype"),
            OsStr::new("u8"),
        ],
        Some(&out),
        &["plain.raw"],
    );
}

#[test]
fn gzip_raw_that_is_short_or_cut_off_exits_2() {
    // A .raw.gz whose stream ends before the volume does (its length cannot be checked up
    // front, so the converter must notice while streaming), and one cut mid-stream.
    let gz = gzip(&Rng::new(3).bytes(3000));
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out.store");
    let short = d.join("short_20x20x20_uint8.raw.gz");
    fs::write(&short, &gz).unwrap();
    fails(
        &[OsStr::new("convert"), p(&short), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["short_20x20x20_uint8.raw.gz"],
    );
    let cut = d.join("cut_10x10x30_uint8.raw.gz");
    fs::write(&cut, &gz[..gz.len() / 2]).unwrap();
    fails(
        &[OsStr::new("convert"), p(&cut), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["cut_10x10x30_uint8.raw.gz"],
    );
    let garbage = d.join("garbage_10x10x30_uint8.raw.gz");
    fs::write(&garbage, Rng::new(9).bytes(3000)).unwrap();
    fails(
        &[
            OsStr::new("convert"),
            p(&garbage),
            OsStr::new("-o"),
            p(&out),
        ],
        Some(&out),
        &["garbage_10x10x30_uint8.raw.gz"],
    );
}

/// gzip-compresses `bytes` (flate2, the converter's own gzip library).
fn gzip(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// Decompresses a .gz file.
fn gunzip(path: &Path) -> Vec<u8> {
    use std::io::Read;
    let mut out = Vec::new();
    flate2::read::MultiGzDecoder::new(fs::File::open(path).unwrap())
        .read_to_end(&mut out)
        .unwrap();
    out
}

#[test]
fn dims_that_overflow_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let raw = d.join("tiny.raw");
    fs::write(&raw, [0u8; 64]).unwrap();
    let out = d.join("out.store");
    for dims in [
        ["4294967296", "4294967296", "4294967296"],
        ["18446744073709551615", "2", "1"],
        ["4294967296", "4294967296", "1"],
        ["0", "4", "4"],
    ] {
        fails(
            &[
                OsStr::new("convert"),
                p(&raw),
                OsStr::new("-o"),
                p(&out),
                OsStr::new("--dims"),
                OsStr::new(dims[0]),
                OsStr::new(dims[1]),
                OsStr::new(dims[2]),
                OsStr::new("--dtype"),
                OsStr::new("f32"),
            ],
            Some(&out),
            &["tiny.raw"],
        );
    }
    // Overflowing dims in a file name too.
    let named = d.join("v_4294967296x4294967296x4294967296_uint16.raw");
    fs::write(&named, [0u8; 64]).unwrap();
    fails(
        &[OsStr::new("convert"), p(&named), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["v_4294967296x4294967296x4294967296_uint16.raw"],
    );
    // And a flag value that does not even fit in u64: clap's error, still exit 2 (clap's
    // multi-line usage text is checked strictly in `clap_errors_are_at_most_three_lines`).
    fails_loosely(
        &[
            OsStr::new("convert"),
            p(&raw),
            OsStr::new("-o"),
            p(&out),
            OsStr::new("--dims"),
            OsStr::new("99999999999999999999999"),
            OsStr::new("1"),
            OsStr::new("1"),
        ],
        Some(&out),
        &["--dims"],
    );
}

#[test]
fn nan_in_f32_volume_is_rejected_unless_non_finite_zero() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dims = [7u64, 5, 3];
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    for (bad, name) in [(f32::NAN, "nan"), (f32::INFINITY, "inf")] {
        let mut vals: Vec<f32> = (0..n).map(|i| i as f32 * 0.5 - 3.0).collect();
        vals[40] = bad;
        let bytes: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
        let raw = d.join(format!("{name}_7x5x3_float32.raw"));
        fs::write(&raw, &bytes).unwrap();
        let out = d.join(format!("{name}.store"));
        // Voxel 40 is (5, 0, 1); the message must point at it.
        fails(
            &[OsStr::new("convert"), p(&raw), OsStr::new("-o"), p(&out)],
            Some(&out),
            &[&format!("{name}_7x5x3_float32.raw"), "(5, 0, 1)"],
        );
        ok(&[
            OsStr::new("convert"),
            p(&raw),
            OsStr::new("-o"),
            p(&out),
            OsStr::new("--non-finite"),
            OsStr::new("zero"),
        ]);
        let exported = d.join(format!("{name}.exported.raw"));
        ok(&[
            OsStr::new("export"),
            p(&out),
            OsStr::new("-o"),
            p(&exported),
        ]);
        vals[40] = if bad.is_nan() { 0.0 } else { f32::MAX };
        let want: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
        assert!(fs::read(&exported).unwrap() == want, "{name} replaced");
    }
    let raw = d.join("x_7x5x3_float32.raw");
    fs::write(&raw, vec![0u8; 4 * n]).unwrap();
    let out = d.join("x.store");
    fails(
        &[
            OsStr::new("convert"),
            p(&raw),
            OsStr::new("-o"),
            p(&out),
            OsStr::new("--non-finite"),
            OsStr::new("ignore"),
        ],
        Some(&out),
        &["--non-finite"],
    );
}

#[test]
fn garbage_nrrd_and_nifti_headers_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out.store");
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("random.nrrd", Rng::new(1).bytes(700)),
        ("random.nii", Rng::new(2).bytes(700)),
        ("random.nii.gz", Rng::new(3).bytes(700)),
        ("empty.nrrd", Vec::new()),
        ("empty.nii", Vec::new()),
        (
            "huge.nrrd",
            b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4294967296 4294967296 4294967296\nencoding: raw\n\n"
                .to_vec(),
        ),
        (
            "short.nrrd",
            b"NRRD0004\ntype: uint16\ndimension: 3\nsizes: 8 8 8\nencoding: raw\n\n\x01\x02".to_vec(),
        ),
        (
            "detached.nhdr",
            b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 8 8 8\nencoding: raw\ndata file: nowhere.raw\n\n"
                .to_vec(),
        ),
        (
            "badtype.nrrd",
            b"NRRD0004\ntype: complex\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n12345678".to_vec(),
        ),
        (
            "dims2.nrrd",
            b"NRRD0004\ntype: uint8\ndimension: 2\nsizes: 2 2\nencoding: raw\n\n1234".to_vec(),
        ),
    ];
    for (name, bytes) in cases {
        let f = d.join(name);
        fs::write(&f, bytes).unwrap();
        // A detached header's missing data file is the file to name.
        let subject = if name == "detached.nhdr" {
            "nowhere.raw"
        } else {
            name
        };
        fails(
            &[OsStr::new("convert"), p(&f), OsStr::new("-o"), p(&out)],
            Some(&out),
            &[subject],
        );
    }
    // A NIfTI-1 header claiming 2^31 voxels a side over a few bytes of data.
    let mut nii = vec![0u8; 352 + 16];
    put_u32(&mut nii, 0, 348);
    let dim: [i16; 8] = [3, i16::MAX, i16::MAX, i16::MAX, 1, 1, 1, 1];
    for (i, v) in dim.iter().enumerate() {
        nii[40 + 2 * i..42 + 2 * i].copy_from_slice(&v.to_le_bytes());
    }
    nii[70..72].copy_from_slice(&2i16.to_le_bytes()); // datatype uint8
    nii[72..74].copy_from_slice(&8i16.to_le_bytes()); // bitpix
    for i in 0..4 {
        nii[76 + 4 * i..80 + 4 * i].copy_from_slice(&1f32.to_le_bytes());
    }
    nii[108..112].copy_from_slice(&352f32.to_le_bytes()); // vox_offset
    nii[344..348].copy_from_slice(b"n+1\0");
    let f = d.join("huge.nii");
    fs::write(&f, nii).unwrap();
    fails(
        &[OsStr::new("convert"), p(&f), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["huge.nii"],
    );
}

// ---------------------------------------------------------------------------------------
// Corrupt stores
// ---------------------------------------------------------------------------------------

#[test]
fn truncated_stores_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = fs::read(small_store(d)).unwrap();
    let data_offset = u64_at(&good, H_DATA_OFFSET) as usize;
    for len in [
        0,
        1,
        7,
        8,
        64,
        HEADER_LEN - 1,
        HEADER_LEN,
        HEADER_LEN + 10,
        data_offset - 1,
        data_offset,
        data_offset + 5,
        good.len() - 1,
    ] {
        assert_store_rejected(d, &format!("trunc{len}.store"), &good[..len], &[]);
    }
    // Extended by a byte: the header's file length no longer matches either.
    let mut longer = good.clone();
    longer.push(0);
    assert_store_rejected(d, "longer.store", &longer, &[]);
}

#[test]
fn garbage_random_wrong_magic_and_future_version_stores_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = fs::read(small_store(d)).unwrap();

    // Garbage header: the magic kept, the rest of the header random.
    let mut b = good.clone();
    b[8..HEADER_LEN].copy_from_slice(&Rng::new(11).bytes(HEADER_LEN - 8));
    assert_store_rejected(d, "garbage-header.store", &b, &[]);

    // Random bytes, small and large.
    assert_store_rejected(d, "random.store", &Rng::new(12).bytes(5000), &[]);
    assert_store_rejected(d, "random-short.store", &Rng::new(13).bytes(100), &[]);

    // Wrong magic on an otherwise good store.
    let mut b = good.clone();
    b[0] = b'X';
    assert_store_rejected(d, "magic.store", &b, &["magic"]);

    // A version from the future, with a header CRC that matches: must say "version".
    let mut b = good.clone();
    assert_eq!(u32_at(&b, H_VERSION), 2);
    put_u32(&mut b, H_VERSION, 3);
    fix_header_crc(&mut b);
    assert_store_rejected(d, "future.store", &b, &["version"]);
    put_u32(&mut b, H_VERSION, u32::MAX);
    fix_header_crc(&mut b);
    assert_store_rejected(d, "future-max.store", &b, &["version"]);

    // A flipped header byte without CRC repair: a checksum mismatch.
    let mut b = good.clone();
    b[H_DIMS] ^= 1;
    assert_store_rejected(d, "header-flip.store", &b, &["checksum"]);

    // Absurd header fields with a matching CRC: dims, dtype, brick count, file length.
    type Patch = Box<dyn Fn(&mut Vec<u8>)>;
    let patches: Vec<(&str, Patch)> = vec![
        ("dims-huge", Box::new(|b| put_u64(b, H_DIMS, 1 << 40))),
        ("dims-zero", Box::new(|b| put_u64(b, H_DIMS + 8, 0))),
        (
            "dims-overflow",
            Box::new(|b| {
                for a in 0..3 {
                    put_u64(b, H_DIMS + 8 * a, 1 << 32);
                }
            }),
        ),
        ("dtype", Box::new(|b| b[H_DTYPE] = 9)),
        (
            "brick-count",
            Box::new(|b| put_u64(b, H_BRICK_COUNT, u64::MAX)),
        ),
        ("file-len", Box::new(|b| put_u64(b, H_FILE_LEN, u64::MAX))),
        (
            "data-offset",
            Box::new(|b| put_u64(b, H_DATA_OFFSET, u64::MAX)),
        ),
        (
            "spacing-nan",
            Box::new(|b| b[40..48].copy_from_slice(&f64::NAN.to_le_bytes())),
        ),
        ("brick-zero", Box::new(|b| put_u32(b, 68, 0))),
        ("brick-huge", Box::new(|b| put_u32(b, 68, u32::MAX))),
    ];
    for (name, patch) in patches {
        let mut b = good.clone();
        patch(&mut b);
        fix_header_crc(&mut b);
        assert_store_rejected(d, &format!("{name}.store"), &b, &[]);
    }
}

#[test]
fn index_offsets_past_the_end_absurd_or_overlapping_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = fs::read(small_store(d)).unwrap();
    let len = good.len() as u64;

    // The header's index offset pointing past the end of the file (CRC repaired).
    let mut b = good.clone();
    put_u64(&mut b, H_INDEX_OFFSET, len + 4096);
    fix_header_crc(&mut b);
    assert_store_rejected(d, "index-past-end.store", &b, &[]);

    // A brick's payload offset past the end, or absurd, with index and header CRCs repaired.
    for (name, off) in [
        ("payload-past-end", len + 100),
        ("payload-at-end", len),
        ("payload-max", u64::MAX - 3),
        ("payload-in-header", 4),
    ] {
        let mut b = good.clone();
        put_u64(&mut b, entry_at(3), off);
        fix_index_crc(&mut b);
        assert_store_rejected(d, &format!("{name}.store"), &b, &["brick 3"]);
    }
    // Absurd payload lengths.
    for (name, l) in [("len-max", u32::MAX), ("len-zero", 0)] {
        let mut b = good.clone();
        put_u32(&mut b, entry_at(5) + 8, l);
        fix_index_crc(&mut b);
        assert_store_rejected(d, &format!("{name}.store"), &b, &["brick 5"]);
    }
    // Two bricks sharing one payload: overlapping offsets.
    let mut b = good.clone();
    let off0 = u64_at(&b, entry_at(0));
    put_u64(&mut b, entry_at(1), off0 + 1);
    fix_index_crc(&mut b);
    assert_store_rejected(d, "overlap.store", &b, &["overlap"]);
    // Overlaps are checked on a level's first use: a frame drawn at level 1 never decodes
    // level 0's index, so it renders (the faulty level-0 frames above exit 2).
    let tf = write_tf(d, "good.json", GOOD_TF);
    let coarse = d.join("coarse.png");
    ok(&[
        OsStr::new("render"),
        p(&d.join("overlap.store")),
        OsStr::new("--tf"),
        p(&tf),
        OsStr::new("--size"),
        OsStr::new("16x16"),
        OsStr::new("--lod"),
        OsStr::new("1"),
        OsStr::new("-o"),
        p(&coarse),
    ]);
    // A NaN value range in an entry.
    let mut b = good.clone();
    b[entry_at(2) + 16..entry_at(2) + 20].copy_from_slice(&f32::NAN.to_le_bytes());
    fix_index_crc(&mut b);
    assert_store_rejected(d, "nan-range.store", &b, &["brick 2"]);
    // An index byte flipped without repair: the index checksum.
    let mut b = good.clone();
    b[entry_at(4) + 2] ^= 0x40;
    assert_store_rejected(d, "index-flip.store", &b, &["index"]);
}

/// A store file written from scratch: a good header for `dims`, `dtype` (0 u8, 1 u16,
/// 2 i16, 3 f32), `brick` and apron 1, and one 1-byte (not valid zstd) payload per brick.
/// Everything `Store::open` checks is consistent, so what a command does next is tested.
fn synthetic_store(dims: [u64; 3], dtype: u8, brick: u32) -> Vec<u8> {
    let counts = dims.map(|d| d.div_ceil(brick as u64));
    let n = (counts[0] * counts[1] * counts[2]) as usize;
    let data_offset = HEADER_LEN + ENTRY_LEN * n;
    let mut b = vec![0u8; data_offset + n];
    b[..8].copy_from_slice(b"PVBRICK\0");
    put_u32(&mut b, H_VERSION, 1);
    put_u32(&mut b, 12, HEADER_LEN as u32);
    for a in 0..3 {
        put_u64(&mut b, H_DIMS + 8 * a, dims[a]);
        b[40 + 8 * a..48 + 8 * a].copy_from_slice(&1f64.to_le_bytes());
    }
    b[H_DTYPE] = dtype;
    put_u32(&mut b, 68, brick);
    put_u32(&mut b, 72, 1);
    put_u64(&mut b, H_BRICK_COUNT, n as u64);
    put_u64(&mut b, H_INDEX_OFFSET, HEADER_LEN as u64);
    put_u64(&mut b, H_DATA_OFFSET, data_offset as u64);
    put_u64(&mut b, H_FILE_LEN, (data_offset + n) as u64);
    b[116..120].copy_from_slice(&1f32.to_le_bytes());
    let zero_crc = crc32fast::hash(&[0]);
    for id in 0..n {
        put_u64(&mut b, entry_at(id), (data_offset + id) as u64);
        put_u32(&mut b, entry_at(id) + 8, 1);
        put_u32(&mut b, entry_at(id) + 12, zero_crc);
    }
    fix_index_crc(&mut b);
    b
}

#[test]
fn header_value_range_outside_the_dtype_exits_2() {
    // Found by hand: the value range sizes the per-store TF tables of integer types, so a
    // u16 header claiming values up to 10¹² made `render` abort allocating 4 TB (SIGABRT,
    // not exit 2). Fixed in bricks/src/format.rs: the range must lie within the dtype.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, u16_store) = make_store(d, "v16", [20, 20, 20], "u16", 16, 1);
    let good = fs::read(&u16_store).unwrap();
    for (name, dtype, lo, hi) in [
        ("u16-max", 1u8, 0f32, 1e12f32),
        ("u16-neg", 1, -1.0, 10.0),
        ("i16-min", 2, -1e6, 0.0),
        ("u8-max", 0, 0.0, 256.0),
        ("f32-inf", 3, f32::NEG_INFINITY, 0.0),
    ] {
        let mut b = good.clone();
        b[H_DTYPE] = dtype;
        b[112..116].copy_from_slice(&lo.to_le_bytes());
        b[116..120].copy_from_slice(&hi.to_le_bytes());
        fix_header_crc(&mut b);
        assert_store_rejected(d, &format!("{name}.store"), &b, &["value range"]);
    }
    // A brick whose range lies outside the volume's (index CRC repaired) is refused too.
    let mut b = good.clone();
    let vmax = f32::from_le_bytes(b[116..120].try_into().unwrap());
    b[entry_at(1) + 20..entry_at(1) + 24].copy_from_slice(&(vmax + 1.0).to_le_bytes());
    fix_index_crc(&mut b);
    assert_store_rejected(d, "entry-range.store", &b, &["brick 1", "value range"]);
}

#[test]
fn convert_of_a_source_claiming_huge_dims_exits_2() {
    // Found by hand: a .raw.gz (or gzip NRRD) cannot be length-checked up front, and the
    // converter allocated its brick-layer window (here 16 slices of 1048576x65536 = 1.1 TB)
    // with `vec!`, aborting the process. Fixed in bricks/src/writer.rs: the window is
    // allocated fallibly and the brick index grows with the data actually read.
    let gz = gzip(&[0u8; 1000]);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out.store");
    let raw = d.join("v_1048576x65536x16_uint8.raw.gz");
    fs::write(&raw, &gz).unwrap();
    fails(
        &[OsStr::new("convert"), p(&raw), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["v_1048576x65536x16_uint8.raw.gz", "memory"],
    );
    // Many bricks, small slices: memory must follow the data read, not the claimed dims.
    let raw = d.join("w_65536x65536x1024_uint8.raw.gz");
    fs::write(&raw, &gz).unwrap();
    fails(
        &[OsStr::new("convert"), p(&raw), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["w_65536x65536x1024_uint8.raw.gz"],
    );
    let mut nrrd =
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 1048576 65536 16\nencoding: gzip\n\n"
            .to_vec();
    nrrd.extend_from_slice(&gz);
    let f = d.join("huge-gz.nrrd");
    fs::write(&f, nrrd).unwrap();
    fails(
        &[OsStr::new("convert"), p(&f), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["huge-gz.nrrd"],
    );
}

/// `export` allocates one brick layer of the output (X·Y·brick voxels) before decoding a
/// brick, so a 100 KB store whose header claims 1024000x256x256 f32 in bricks of 256 makes
/// it allocate 268 GB and abort (SIGABRT, exit 134). The fix belongs in crates/cli/src/commands/store.rs
/// (allocate fallibly, or write the layer in rows of bricks, or bound it by the file's size).
#[test]
fn export_of_a_store_claiming_a_huge_slice_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("wide.store");
    fs::write(&store, synthetic_store([256 * 4000, 256, 256], 3, 256)).unwrap();
    let out = d.join("wide.raw");
    fails(
        &[OsStr::new("export"), p(&store), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["wide.store"],
    );
}

#[test]
fn synthetic_store_with_undecodable_payloads_fails_per_brick() {
    // The synthetic store passes every check of `open`; its 1-byte payloads are not zstd.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("synthetic.store");
    fs::write(&store, synthetic_store([40, 20, 20], 1, 16)).unwrap();
    ok(&[OsStr::new("info"), p(&store)]);
    let out = d.join("s.raw");
    fails(
        &[OsStr::new("export"), p(&store), OsStr::new("-o"), p(&out)],
        Some(&out),
        &["synthetic.store", "brick"],
    );
    fails_loosely(&[OsStr::new("verify"), p(&store)], None, &["brick 0"]);
}

/// Export of a store with one corrupt brick: exit 2 with one line naming the brick, and
/// `verify` reports it too. Other commands must fail cleanly as well.
fn assert_one_bad_brick(d: &Path, name: &str, bytes: &[u8], brick: usize, mention: &str) {
    let store = d.join(name);
    fs::write(&store, bytes).unwrap();
    let exported = d.join(format!("{name}.raw"));
    let needle = format!("brick {brick}");
    let err = fails(
        &[
            OsStr::new("export"),
            p(&store),
            OsStr::new("-o"),
            p(&exported),
        ],
        Some(&exported),
        &[name, &needle, mention],
    );
    assert_eq!(err.lines().count(), 1, "export: one line: {err}");
    let err = fails(&[OsStr::new("verify"), p(&store)], None, &[name, &needle]);
    assert!(err.contains("1 of"), "verify counts the bad brick: {err}");
    // info reads only the header and index, which are fine.
    ok(&[OsStr::new("info"), p(&store)]);
    // A reference render reads every brick, so must fail too, without an image.
    let tf = write_tf(d, "good.json", GOOD_TF);
    let png = d.join(format!("{name}.png"));
    fails(
        &[
            OsStr::new("render"),
            p(&store),
            OsStr::new("--tf"),
            p(&tf),
            OsStr::new("--cull"),
            OsStr::new("none"),
            OsStr::new("--size"),
            OsStr::new("24x24"),
            // Full resolution, where the flipped byte is (a tiny image picks a coarse level).
            OsStr::new("--lod"),
            OsStr::new("0"),
            OsStr::new("--k"),
            OsStr::new("1,1"),
            OsStr::new("-o"),
            p(&png),
        ],
        Some(&png),
        &[name],
    );
}

#[test]
fn flipped_payload_byte_names_the_brick_in_export_and_verify() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = small_store(d);
    let good = fs::read(&store).unwrap();
    let bricks = u64_at(&good, H_BRICK_COUNT) as usize;
    for brick in [0, 7, bricks - 1] {
        let off = u64_at(&good, entry_at(brick)) as usize;
        let len = u32_at(&good, entry_at(brick) + 8) as usize;
        let mut b = good.clone();
        b[off + len / 2] ^= 0x10;
        assert_one_bad_brick(d, &format!("flip{brick}.store"), &b, brick, "checksum");
    }
}

#[test]
fn payload_that_decodes_to_the_wrong_size_names_the_brick() {
    // The payload CRCs are right, but the dtype byte (with a good header CRC) says u16 over
    // payloads of u8 bricks: each decodes to half the expected size. And u8 over u16
    // payloads: each decodes to more than the buffer. Both must be caught per brick, not
    // read out of bounds.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, u8_store) = make_store(d, "a", [20, 20, 20], "u8", 16, 1);
    let mut b = fs::read(&u8_store).unwrap();
    b[H_DTYPE] = 1;
    fix_header_crc(&mut b);
    let store = d.join("u8-as-u16.store");
    fs::write(&store, &b).unwrap();
    let exported = d.join("x.raw");
    fails(
        &[
            OsStr::new("export"),
            p(&store),
            OsStr::new("-o"),
            p(&exported),
        ],
        Some(&exported),
        &["u8-as-u16.store", "brick"],
    );
    // Every brick is bad here; `verify` lists them (more than three lines, see
    // `verify_of_a_store_with_many_bad_bricks_prints_at_most_three_lines`).
    fails_loosely(&[OsStr::new("verify"), p(&store)], None, &["brick 0"]);

    // u16 values below 256, so that the value range is one u8 can hold too.
    let mut rng = Rng::new(2);
    let small: Vec<u8> = (0..8000)
        .flat_map(|_| ((rng.next() % 256) as u16).to_le_bytes())
        .collect();
    let raw = d.join("b_20x20x20_uint16.raw");
    fs::write(&raw, small).unwrap();
    let u16_store = d.join("b.store");
    ok(&[
        OsStr::new("convert"),
        p(&raw),
        OsStr::new("-o"),
        p(&u16_store),
    ]);
    let mut b = fs::read(&u16_store).unwrap();
    b[H_DTYPE] = 0;
    fix_header_crc(&mut b);
    let store = d.join("u16-as-u8.store");
    fs::write(&store, &b).unwrap();
    fails(
        &[
            OsStr::new("export"),
            p(&store),
            OsStr::new("-o"),
            p(&exported),
        ],
        Some(&exported),
        &["u16-as-u8.store", "brick"],
    );

    // A payload replaced by another valid-looking zstd frame of the right CRC but garbage
    // content: take brick 0's bytes, scramble its tail, repair its CRC and the index CRC.
    let mut b = fs::read(&u8_store).unwrap();
    let off = u64_at(&b, entry_at(0)) as usize;
    let len = u32_at(&b, entry_at(0) + 8) as usize;
    let junk = Rng::new(5).bytes(len - 8);
    b[off + 8..off + len].copy_from_slice(&junk);
    let crc = crc32fast::hash(&b[off..off + len]);
    put_u32(&mut b, entry_at(0) + 12, crc);
    fix_index_crc(&mut b);
    let store = d.join("scrambled.store");
    fs::write(&store, &b).unwrap();
    fails(
        &[
            OsStr::new("export"),
            p(&store),
            OsStr::new("-o"),
            p(&exported),
        ],
        Some(&exported),
        &["scrambled.store", "brick 0"],
    );
}

/// `verify` of a store whose every brick is bad prints one line per bad brick (up to 20)
/// plus a summary: more than the contract's three stderr lines. The fix belongs in
/// crates/cli/src/commands/store.rs (e.g. list the bad bricks on stdout, or name the first few and the
/// count in one stderr line).
#[test]
fn verify_of_a_store_with_many_bad_bricks_prints_at_most_three_lines() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = small_store(d);
    let mut b = fs::read(&store).unwrap();
    let bricks = u64_at(&b, H_BRICK_COUNT) as usize;
    for id in 0..bricks {
        let off = u64_at(&b, entry_at(id)) as usize;
        b[off + 3] ^= 0xff;
    }
    let bad = d.join("all-bad.store");
    fs::write(&bad, &b).unwrap();
    fails(
        &[OsStr::new("verify"), p(&bad)],
        None,
        &["all-bad.store", "brick"],
    );
}

#[test]
fn export_region_flags_are_validated() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = small_store(d);
    let out = d.join("region.raw");
    for region in [
        "0,0,0,41,1,1",
        "5,0,0,5,1,1",
        "1,2,3",
        "a,b,c,d,e,f",
        "0,0,0,-1,1,1",
        "",
    ] {
        fails(
            &[
                OsStr::new("export"),
                p(&store),
                OsStr::new("-o"),
                p(&out),
                OsStr::new("--region"),
                OsStr::new(region),
            ],
            Some(&out),
            &["--region"],
        );
    }
}

// ---------------------------------------------------------------------------------------
// Transfer functions and render flags
// ---------------------------------------------------------------------------------------

fn render_args<'a>(
    store: &'a Path,
    tf: &'a Path,
    png: &'a Path,
    extra: &[&'a str],
) -> Vec<&'a OsStr> {
    let mut v: Vec<&OsStr> = vec![
        OsStr::new("render"),
        p(store),
        OsStr::new("--tf"),
        p(tf),
        OsStr::new("-o"),
        p(png),
    ];
    // A small image unless the case is about --size itself.
    if !extra.iter().any(|e| e.starts_with("--size")) {
        v.extend([OsStr::new("--size"), OsStr::new("16x12")]);
    }
    v.extend(extra.iter().map(|s| OsStr::new(*s)));
    v
}

#[test]
fn bad_tf_files_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = small_store(d);
    let png = d.join("img.png");
    // The good TF renders: the failures below are the TF's.
    let good = write_tf(d, "good.json", GOOD_TF);
    ok(&render_args(&store, &good, &png, &[]));
    fs::remove_file(&png).unwrap();
    let one = |opacity: &str| format!(r#"{{ "bases": [ {{ "opacity": {opacity} }} ] }}"#);
    let cases: Vec<(&str, String, &str)> = vec![
        ("unsorted.json", one("[[60, 0.1], [10, 0.2]]"), "sorted"),
        ("opacity-one.json", one("[[10, 0.0], [60, 1.0]]"), "[0, 1)"),
        (
            "opacity-negative.json",
            one("[[10, -0.1], [60, 0.2]]"),
            "[0, 1)",
        ),
        ("opacity-big.json", one("[[10, 0.0], [60, 7]]"), "[0, 1)"),
        (
            "point-arity.json",
            one("[[10, 0.0, 3], [60, 0.2]]"),
            "opacity",
        ),
        ("no-points.json", one("[]"), "opacity"),
        (
            "broken.json",
            r#"{ "bases": [ { "opacity": [[10, 0.0], "#.into(),
            "json",
        ),
        ("not-json.json", "\u{0}\u{1}garbage".into(), "json"),
        ("empty.json", String::new(), "json"),
        ("no-bases.json", r#"{ "bases": [] }"#.into(), "basis"),
        (
            "unknown-field.json",
            r#"{ "bases": [ { "opacity": [[1, 0.1]] } ], "wieghts": [1] }"#.into(),
            "json",
        ),
        (
            "weights-count.json",
            r#"{ "bases": [ { "opacity": [[1, 0.1], [9, 0.1]] } ], "weights": [1, 2] }"#.into(),
            "weights",
        ),
        (
            "weights-negative.json",
            r#"{ "bases": [ { "opacity": [[1, 0.1], [9, 0.1]] } ], "weights": [-0.5] }"#.into(),
            "weight",
        ),
        (
            "color-range.json",
            r#"{ "bases": [ { "opacity": [[1, 0.1]], "color": [[1, 2.0, 0, 0]] } ] }"#.into(),
            "colour",
        ),
        (
            "color-unsorted.json",
            r#"{ "bases": [ { "opacity": [[1, 0.1]], "color": [[5, 1, 1, 1], [1, 1, 1, 1]] } ] }"#
                .into(),
            "sorted",
        ),
    ];
    for (name, text, why) in cases {
        let tf = write_tf(d, name, &text);
        fails(
            &render_args(&store, &tf, &png, &[]),
            Some(&png),
            &[name, why],
        );
        // pof reads the TF the same way and must not leave a POF file.
        fails(
            &[OsStr::new("pof"), p(&store), OsStr::new("--tf"), p(&tf)],
            Some(&pof_path(&store)),
            &[name],
        );
    }
    // A TF that is a folder, not a file.
    fails(&render_args(&store, d, &png, &[]), Some(&png), &[]);
}

#[test]
fn bad_render_flags_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = small_store(d);
    let tf = write_tf(d, "good.json", GOOD_TF);
    let png = d.join("img.png");
    ok(&render_args(
        &store,
        &tf,
        &png,
        &["--k", "0.5,2", "--threads", "2"],
    ));
    fs::remove_file(&png).unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--theta", "NaN"], "--theta"),
        (&["--theta", "inf"], "--theta"),
        (&["--theta=-inf"], "--theta"),
        (&["--phi", "NaN"], "--phi"),
        (&["--phi", "inf"], "--phi"),
        (&["--size", "0x10"], "--size"),
        (&["--size", "10x0"], "--size"),
        (&["--size", "10"], "--size"),
        (&["--size", "100000x10"], "--size"),
        (&["--k", "1"], "--k"),
        (&["--k", "1,1,1"], "--k"),
        (&["--k", "1,-1"], "--k"),
        (&["--k", "1,NaN"], "--k"),
        (&["--k", "1,inf"], "--k"),
        (&["--k", "1,x"], "--k"),
        (&["--k", ""], "--k"),
        (&["--threads", "0"], "--threads"),
        (&["--cull", "pof"], "pof"),
        (&["--cull", "bogus"], "--cull"),
        (&["--step", "0"], "--step"),
        (&["--step", "NaN"], "--step"),
        (&["--step", "-1"], "--step"),
        (&["--threshold", "1.5"], "--threshold"),
        (&["--threshold", "NaN"], "--threshold"),
        (&["--fov", "NaN"], "--fov"),
        (&["--fov", "0"], "--fov"),
        (&["--fov", "180"], "--fov"),
        (&["--cache-mb", "0"], "--cache-mb"),
        (&["--caster", "gpu"], "--caster"),
        (&["--pof-combine", "sets"], "sets"),
        (&["--pof", "/nonexistent/x.pof"], "x.pof"),
    ];
    for (extra, mention) in cases {
        fails(
            &render_args(&store, &tf, &png, extra),
            Some(&png),
            &[mention],
        );
    }
    // Values clap itself refuses: exit 2 and the flag named, though in clap's multi-line
    // format (see `clap_errors_are_at_most_three_lines`).
    for (extra, mention) in CLAP_REFUSED {
        fails_loosely(
            &render_args(&store, &tf, &png, extra),
            Some(&png),
            &[mention],
        );
    }
    // -o into a folder that does not exist, and -o naming a folder.
    let nested = d.join("no-such-folder").join("img.png");
    fails(
        &render_args(&store, &tf, &nested, &[]),
        Some(&nested),
        &["no-such-folder"],
    );
    fails(&render_args(&store, &tf, d, &[]), None, &[]);
    let stats = d.join("nope").join("s.json");
    fails(
        &render_args(&store, &tf, &png, &["--stats", stats.to_str().unwrap()]),
        Some(&png),
        &["nope"],
    );
    let pfm = d.join("nope").join("f.pfm");
    fails(
        &render_args(&store, &tf, &png, &["--float", pfm.to_str().unwrap()]),
        Some(&png),
        &["nope"],
    );
}

/// Render flags that clap refuses before pofvol sees them.
const CLAP_REFUSED: &[(&[&str], &str)] = &[
    (&["--theta", "-inf"], "-i"),
    (&["--threads", "-1"], "-1"),
    (&["--threads", "many"], "--threads"),
    (&["--ortho", "--fov", "30"], "--fov"),
    (&["--bogus-flag"], "--bogus-flag"),
    (&["--size"], "--size"),
];

/// The contract's "one clear line" (at most three) holds for clap's errors too.
/// Today main.rs calls `Cli::parse()`, whose errors are clap's 4–7 line usage text with
/// blank lines; the fix belongs in src/main.rs (`Cli::try_parse()`, print the error's first
/// line plus a "see --help" hint, exit 2; keep `--help`/`--version` as they are).
#[test]
fn clap_errors_are_at_most_three_lines() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = small_store(d);
    let tf = write_tf(d, "good.json", GOOD_TF);
    let png = d.join("img.png");
    for (extra, mention) in CLAP_REFUSED {
        fails(
            &render_args(&store, &tf, &png, extra),
            Some(&png),
            &[mention],
        );
    }
    let out = d.join("o.store");
    fails(
        &[
            OsStr::new("convert"),
            p(&store),
            OsStr::new("-o"),
            p(&out),
            OsStr::new("--dims"),
            OsStr::new("99999999999999999999999"),
            OsStr::new("1"),
            OsStr::new("1"),
        ],
        Some(&out),
        &["--dims"],
    );
    fails(&[OsStr::new("no-such-command")], None, &["no-such-command"]);
    // `pofvol` alone lists the commands (more than three lines): tests/first_contact.rs.
}

#[test]
fn bad_flags_of_other_commands_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = small_store(d);
    let tf = write_tf(d, "good.json", GOOD_TF);
    let raw = d.join("v_8x8x8_uint8.raw");
    fs::write(&raw, [1u8; 512]).unwrap();
    let out = d.join("out.store");
    let convert = |extra: &[&str], mention: &str| {
        let mut a = vec![OsStr::new("convert"), p(&raw), OsStr::new("-o"), p(&out)];
        a.extend(extra.iter().map(OsStr::new));
        fails(&a, Some(&out), &[mention]);
    };
    convert(&["--brick", "0"], "--brick");
    convert(&["--brick", "1"], "--brick");
    convert(&["--brick", "100000"], "--brick");
    convert(&["--level", "0"], "--level");
    convert(&["--level", "99"], "--level");
    convert(&["--dtype", "complex"], "--dtype");
    convert(&["--spacing", "1", "0", "1"], "spacing");
    convert(&["--spacing", "1", "NaN", "1"], "spacing");
    convert(&["--spacing", "-1", "1", "1"], "spacing");
    convert(&["--curve", "peano"], "--curve");
    let nested = d.join("missing-dir").join("s.store");
    fails(
        &[OsStr::new("convert"), p(&raw), OsStr::new("-o"), p(&nested)],
        Some(&nested),
        &["missing-dir"],
    );
    // pof: bad views, encodings, threads, output folder.
    let pof = pof_path(&store);
    for (extra, mention) in [
        (&["--views", "0x0"][..], "--views"),
        (&["--views", "abc"][..], "--views"),
        (&["--encoding", "zip"][..], "--encoding"),
        (&["--threads", "0"][..], "--threads"),
    ] {
        let mut a = vec![OsStr::new("pof"), p(&store), OsStr::new("--tf"), p(&tf)];
        a.extend(extra.iter().map(OsStr::new));
        fails(&a, Some(&pof), &[mention]);
    }
    let nested = d.join("missing-dir").join("x.pof");
    fails(
        &[
            OsStr::new("pof"),
            p(&store),
            OsStr::new("--tf"),
            p(&tf),
            OsStr::new("-o"),
            p(&nested),
        ],
        Some(&nested),
        &["missing-dir"],
    );
    // export and synth into a missing folder; synth with absurd dims.
    let nested = d.join("missing-dir").join("x.raw");
    fails(
        &[
            OsStr::new("export"),
            p(&store),
            OsStr::new("-o"),
            p(&nested),
        ],
        Some(&nested),
        &["missing-dir"],
    );
    fails(
        &[
            OsStr::new("synth"),
            OsStr::new("-o"),
            p(&nested),
            OsStr::new("--dims"),
            OsStr::new("4"),
            OsStr::new("4"),
            OsStr::new("4"),
        ],
        Some(&nested),
        &["missing-dir"],
    );
    let synth_out = d.join("s.raw");
    for dims in [["0", "4", "4"], ["4294967296", "4294967296", "4294967296"]] {
        fails(
            &[
                OsStr::new("synth"),
                OsStr::new("-o"),
                p(&synth_out),
                OsStr::new("--dims"),
                OsStr::new(dims[0]),
                OsStr::new(dims[1]),
                OsStr::new(dims[2]),
            ],
            Some(&synth_out),
            &["--dims"],
        );
    }
    // compare: missing and garbage images.
    let junk = d.join("junk.png");
    fs::write(&junk, Rng::new(4).bytes(300)).unwrap();
    fails(
        &[OsStr::new("compare"), p(&junk), p(&d.join("none.png"))],
        None,
        &[],
    );
    fails(
        &[OsStr::new("compare"), p(&junk), p(&junk)],
        None,
        &["junk.png"],
    );
}

// ---------------------------------------------------------------------------------------
// Atomic outputs: a convert killed half-way
// ---------------------------------------------------------------------------------------

/// Starts `convert raw -o target`, lets it run ~100 ms, SIGKILLs it. Returns whether it was
/// still running when killed (if it had finished, the kill proves nothing).
fn kill_convert_midway(raw: &Path, target: &Path) -> bool {
    let mut child = pofvol()
        .args([OsStr::new("convert"), p(raw), OsStr::new("-o"), p(target)])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let running = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    child.wait().unwrap();
    running
}

#[test]
fn convert_killed_half_way_leaves_no_file_under_the_target_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 256x256x512 u16 = 64 MiB: far more than 100 ms of converting on any machine.
    let dims = [256usize, 256, 512];
    let raw = d.join("big_256x256x512_uint16.raw");
    {
        let mut rng = Rng::new(42);
        let mut bytes = Vec::with_capacity(dims.iter().product::<usize>() * 2);
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let v = ((x ^ y) + z) as u16 + (rng.next() % 16) as u16;
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        fs::write(&raw, bytes).unwrap();
    }
    let target = d.join("big.store");
    let started = Instant::now();
    let running = kill_convert_midway(&raw, &target);
    assert!(
        running,
        "convert finished in 100 ms: the kill tested nothing"
    );
    assert!(
        !target.exists(),
        "a killed convert left {} behind",
        target.display()
    );
    // Nothing visible either: leftovers may only be hidden temporaries.
    for e in fs::read_dir(d).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            name.starts_with('.') || name == "big_256x256x512_uint16.raw",
            "unexpected file {name} after a killed convert"
        );
    }

    // Over an existing store: the old one must survive a killed convert byte for byte.
    let (_, old) = make_store(d, "old", [9, 9, 9], "u8", 16, 3);
    let before = fs::read(&old).unwrap();
    let running = kill_convert_midway(&raw, &old);
    assert!(
        running,
        "convert finished in 100 ms: the kill tested nothing"
    );
    assert!(
        fs::read(&old).unwrap() == before,
        "the old store was changed"
    );
    ok(&[OsStr::new("verify"), p(&old)]);
    assert!(started.elapsed() < Duration::from_secs(30));
}

// ---------------------------------------------------------------------------------------
// Round trips: convert → export is byte-exact
// ---------------------------------------------------------------------------------------

/// Converts `raw` (dims from flags or its name) and exports it; returns the exported bytes.
fn convert_export(d: &Path, raw: &Path, extra: &[&str]) -> Vec<u8> {
    let name = raw.file_name().unwrap().to_string_lossy().into_owned();
    let store = d.join(format!("{name}.store"));
    let out = d.join(format!("{name}.exported"));
    let mut a = vec![OsStr::new("convert"), p(raw), OsStr::new("-o"), p(&store)];
    a.extend(extra.iter().map(OsStr::new));
    ok(&a);
    ok(&[OsStr::new("verify"), p(&store)]);
    ok(&[OsStr::new("export"), p(&store), OsStr::new("-o"), p(&out)]);
    let bytes = fs::read(&out).unwrap();
    fs::remove_file(&store).unwrap();
    fs::remove_file(&out).unwrap();
    bytes
}

#[test]
fn convert_export_round_trips_dims_not_multiple_of_the_brick() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: &[([u64; 3], &str, &[&str])] = &[
        ([17, 33, 5], "u8", &[]),
        ([31, 16, 47], "u16", &[]),
        ([5, 3, 2], "i16", &[]),
        ([19, 7, 23], "f32", &[]),
        ([1, 1, 1], "u8", &[]),
        ([1, 40, 1], "u16", &["--brick", "8"]),
        ([33, 2, 17], "f32", &["--brick", "4", "--curve", "z"]),
        ([18, 18, 18], "i16", &["--brick", "17", "--level", "19"]),
    ];
    for (i, (dims, dtype, extra)) in cases.iter().enumerate() {
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        let bytes = random_voxels(&mut Rng::new(100 + i as u64), dtype, n);
        let raw = d.join(format!("case{i}.raw"));
        fs::write(&raw, &bytes).unwrap();
        let ds = dims.map(|x| x.to_string());
        let mut args = vec!["--dims", &ds[0], &ds[1], &ds[2], "--dtype", dtype];
        args.extend_from_slice(extra);
        let got = convert_export(d, &raw, &args);
        assert!(
            got == bytes,
            "{dims:?} {dtype} {extra:?}: export differs from input"
        );
    }
    // A region export matches the same sub-box of the input.
    let dims = [17usize, 33, 5];
    let bytes = random_voxels(&mut Rng::new(100), "u8", dims.iter().product());
    let raw = d.join("r_17x33x5_uint8.raw");
    fs::write(&raw, &bytes).unwrap();
    let store = d.join("r.store");
    ok(&[OsStr::new("convert"), p(&raw), OsStr::new("-o"), p(&store)]);
    let out = d.join("r.region");
    ok(&[
        OsStr::new("export"),
        p(&store),
        OsStr::new("-o"),
        p(&out),
        OsStr::new("--region"),
        OsStr::new("3,15,1,17,33,4"),
    ]);
    let mut want = Vec::new();
    for z in 1..4 {
        for y in 15..33 {
            want.extend_from_slice(
                &bytes[(z * dims[1] + y) * dims[0] + 3..(z * dims[1] + y) * dims[0] + 17],
            );
        }
    }
    assert!(fs::read(&out).unwrap() == want, "region export differs");
}

#[test]
fn convert_export_round_trips_the_shared_data() {
    let data = common::repo_root().join("../shared/data");
    let data = if data.is_dir() {
        data
    } else {
        PathBuf::from("/work/shared/data")
    };
    let Ok(entries) = fs::read_dir(&data) else {
        // CI has the data: there a missing folder is a failure, not a pass.
        assert!(
            std::env::var("CI").map_or(true, |v| v != "true"),
            "{} is missing and CI=true: this test must not skip under CI",
            data.display()
        );
        eprintln!("{} missing; skipping", data.display());
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p.to_string_lossy();
            n.ends_with(".raw") || n.ends_with(".raw.gz")
        })
        .collect();
    files.sort();
    for f in files {
        let want = if f.extension().is_some_and(|e| e == "gz") {
            gunzip(&f)
        } else {
            fs::read(&f).unwrap()
        };
        let got = convert_export(d, &f, &[]);
        assert!(
            got == want,
            "{}: export differs from the input",
            f.display()
        );
    }
}

// ---------------------------------------------------------------------------------------
// Fuzzer findings (fuzz/, see fuzz/README.md)
// ---------------------------------------------------------------------------------------

/// Found by `fuzz/fuzz_targets/tf_parse.rs` on its very first seed (peers' tooth.json):
/// `Basis::color_at(NaN)` panics with an index underflow (src/tf/mod.rs `color_at`: no
/// comparison with NaN holds, `partition_point` returns 0 and `p[i - 1]` is read).
/// `opacity_at(NaN)` does not panic but returns the first point's opacity instead of 0.
/// Not reachable from the CLI today (stores refuse non-finite voxels and table axes are
/// finite), but a public function of the library must not panic on a float input. The fix
/// belongs in src/tf/mod.rs (return the first colour / zero opacity for NaN).
#[test]
fn basis_color_at_nan_does_not_panic() {
    // fuzz/regressions/tf_parse/crash-864db34b…, the fuzzer's input.
    let text = r#"{ "bases": [
    { "name": "dentin", "opacity": [[650, 0.0], [800, 0.05], [1000, 0.0]], "color": [[650, 0.9, 0.8, 0.6], [1000, 0.9, 0.8, 0.6]] },
    { "name": "enamel", "opacity": [[1050, 0.0], [1150, 0.6], [1300, 0.6]], "color": [[1050, 1.0, 1.0, 1.0], [1300, 1.0, 1.0, 1.0]] } ],
  "weights": [1.0, 1.0] }"#;
    let tf = pofvol::tf::TfFamily::parse(text).expect("the seed is a valid TF");
    for b in &tf.bases {
        let c = std::panic::catch_unwind(|| b.color_at(f64::NAN));
        assert!(c.is_ok(), "color_at(NaN) panicked for basis {}", b.name);
        assert_eq!(b.opacity_at(f64::NAN), 0.0, "opacity_at(NaN)");
    }
}

/// Rendering to a device (`-o /dev/null`) writes to it, and must never replace the device
/// node with a regular file by renaming a temporary over it.
#[test]
fn output_to_a_device_is_written_in_place() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("d_8x8x8_uint8.raw");
    std::fs::write(&raw, vec![7u8; 512]).unwrap();
    let exe = env!("CARGO_BIN_EXE_pofvol");
    let store = dir.path().join("d.store");
    let ok = std::process::Command::new(exe)
        .arg("convert")
        .arg(&raw)
        .arg("-o")
        .arg(&store)
        .status()
        .unwrap();
    assert!(ok.success());
    let ok = std::process::Command::new(exe)
        .args(["export"])
        .arg(&store)
        .args(["-o", "/dev/null"])
        .status()
        .unwrap();
    assert!(ok.success());
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device(),
        "/dev/null was replaced"
    );
}
