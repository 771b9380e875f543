//! First contact: what a new user trips over, each tried again the same way
//! through the real binary. Errors keep their point (one line); nothing panics on
//! a closed or full stdout or on a folder where a file belongs; silent fallbacks warn; the
//! camera's `--up`, `--zoom` and `--background` do what the guide says; stats say what they
//! describe; `info --histogram` counts every voxel once.

mod common;

use common::binary::{ok, pofvol, read_pfm, run, s, show};

use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs a command that must fail the contract's way (exit 2, 1 to 3 lines, no panic) and
/// mention every word of `mention`; returns stderr.
fn fails<S: AsRef<OsStr>>(args: &[S], mention: &[&str]) -> String {
    let o = run(args);
    let e = stderr(&o);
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

/// A 32³ u8 volume: a faint blue ball (value 100) in the middle and a bright yellow blob
/// (200) near the top (high z) and towards +x, apart from the ball, so the image's up and
/// right can be told apart (the red channel sees only the blob).
fn scene(dir: &Path) -> (PathBuf, PathBuf) {
    let n = 32usize;
    let mut v = vec![0u8; n * n * n];
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let d = |cx: f64, cy: f64, cz: f64| {
                    ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) + (z as f64 - cz).powi(2))
                        .sqrt()
                };
                let mut val = 0u8;
                if d(15.5, 15.5, 15.5) < 7.0 {
                    val = 100;
                }
                if d(22.0, 15.5, 24.0) < 3.0 {
                    val = 200;
                }
                v[(z * n + y) * n + x] = val;
            }
        }
    }
    let raw = dir.join("v_32x32x32_uint8.raw");
    fs::write(&raw, v).unwrap();
    let store = dir.join("v.store");
    ok(&["convert", s(&raw), "-o", s(&store), "--brick", "8"]);
    let tf = dir.join("tf.json");
    fs::write(
        &tf,
        r#"{ "bases": [
            { "name": "ball", "opacity": [[50, 0.0], [100, 0.05], [150, 0.0]],
              "color": [[50, 0.0, 0.0, 1.0], [150, 0.0, 0.0, 1.0]] },
            { "name": "blob", "opacity": [[150, 0.0], [200, 0.9], [255, 0.9]],
              "color": [[150, 1.0, 0.9, 0.2], [255, 1.0, 0.9, 0.2]] } ] }"#,
    )
    .unwrap();
    (store, tf)
}

/// Reads an 8-bit PNG as (width, height, channels, bytes).
fn read_png(path: &Path) -> (usize, usize, usize, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, ch, buf)
}

/// The brightness-weighted mean pixel position (x, y) of an image.
fn centroid(w: usize, px: &[[f32; 3]]) -> (f64, f64) {
    let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
    for (i, p) in px.iter().enumerate() {
        // The blob is yellow (red and green), the ball blue: weight by red.
        let m = p[0] as f64;
        sx += m * (i % w) as f64;
        sy += m * (i / w) as f64;
        sw += m;
    }
    assert!(sw > 0.0, "the image is black");
    (sx / sw, sy / sw)
}

#[test]
fn clap_errors_keep_the_missing_argument_and_the_suggestion() {
    let e = fails(&["rendr"], &["rendr", "similar", "'render'"]);
    assert_eq!(e.lines().count(), 1, "{e}");
    // Each missing argument is named, not "(see --help)" alone.
    fails(&["render", "x.store", "-o", "x.png"], &["--tf"]);
    fails(&["render", "x.store"], &["--tf", "--output"]);
    fails(
        &[
            "render", "x.store", "--tf", "t.json", "-o", "x.png", "--thta", "3",
        ],
        &["--thta", "--theta"],
    );
}

#[test]
fn pofvol_alone_lists_the_commands() {
    let o = run(&[] as &[&str]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    for c in ["convert", "info", "pof", "render", "demo", "docs/GUIDE.md"] {
        assert!(e.contains(c), "the command list names {c}: {e}");
    }
}

#[test]
fn negative_numbers_reach_the_real_checks() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let png = dir.path().join("x.png");
    let base = [
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "-o",
        s(&png),
        "--size",
        "8x8",
    ];
    let with = |extra: &[&'static str]| base.iter().chain(extra).copied().collect::<Vec<_>>();
    fails(&with(&["--k", "-1,1"]), &["--k", "weight -1"]);
    fails(&with(&["--zoom", "-2"]), &["--zoom"]);
    fails(
        &with(&["--up", "0", "-1", "0"]),
        &["--up", "along the view"],
    );
    fails(
        &with(&["--background", "0", "-1", "0"]),
        &["--background", "-1"],
    );
    assert!(!png.exists());
}

#[test]
fn closed_stdout_ends_quietly_and_a_full_one_is_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _) = scene(dir.path());
    // A pipe whose reader is gone before pofvol writes (`pofvol info | head` once head has
    // what it wants): a normal end, exit 0 and nothing on stderr.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = pofvol()
        .args(["info", s(&store), "--histogram"])
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{e}");
    assert!(e.is_empty(), "{e}");
    if let Ok(full) = fs::OpenOptions::new().write(true).open("/dev/full") {
        let o = pofvol()
            .args(["info", s(&store), "--json"])
            .stdout(full)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(e.contains("stdout") && e.contains("No space"), "{e}");
    }
}

#[test]
fn a_folder_where_a_file_belongs_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, tf) = scene(d);
    let folder = d.join("sub");
    fs::create_dir(&folder).unwrap();
    fails(&["info", s(&folder)], &["sub", "folder"]);
    fails(
        &[
            "render",
            s(&folder),
            "--tf",
            s(&tf),
            "-o",
            s(&d.join("x.png")),
        ],
        &["sub", "folder"],
    );
    let out = d.join("o.store");
    fails(
        &[
            "convert",
            s(&folder),
            "-o",
            s(&out),
            "--dims",
            "16",
            "16",
            "1",
        ],
        &["sub", "folder"],
    );
    assert!(!out.exists());
}

#[test]
fn dims_or_dtype_that_contradict_the_file_name_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let raw = d.join("v_8x8x4_uint8.raw");
    fs::write(&raw, [7u8; 256]).unwrap();
    let out = d.join("o.store");
    // Same length, other shape: would convert to a wrong volume without a word.
    fails(
        &["convert", s(&raw), "-o", s(&out), "--dims", "4", "8", "8"],
        &["--dims 4 8 8", "8x8x4"],
    );
    fails(
        &["convert", s(&raw), "-o", s(&out), "--dtype", "u16"],
        &["--dtype", "u8"],
    );
    assert!(!out.exists());
    ok(&["convert", s(&raw), "-o", s(&out), "--dims", "8", "8", "4"]);
}

#[test]
fn output_format_follows_the_extension() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let args = |o: &Path| {
        [
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "--size",
            "8x8",
            "-o",
            s(o),
        ]
        .map(String::from)
        .to_vec()
    };
    let jpg = dir.path().join("x.jpg");
    fails(&args(&jpg), &["x.jpg", ".jpg", ".png"]);
    assert!(!jpg.exists());
    let pfm = dir.path().join("x.PFM");
    ok(&args(&pfm));
    assert!(fs::read(&pfm).unwrap().starts_with(b"PF\n"));
    let png = dir.path().join("x.png");
    ok(&args(&png));
    assert!(fs::read(&png).unwrap().starts_with(b"\x89PNG"));
}

#[test]
fn a_tf_that_misses_the_data_warns() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _) = scene(dir.path());
    let tf = dir.path().join("hu.json");
    // Hounsfield-style points for u8 data (0..200 here): nothing is ever seen.
    fs::write(
        &tf,
        r#"{ "bases": [ { "opacity": [[300, 0.0], [1000, 0.5]] } ] }"#,
    )
    .unwrap();
    let png = dir.path().join("x.png");
    let o = ok(&[
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "--size",
        "8x8",
        "-o",
        s(&png),
    ]);
    let e = stderr(&o);
    assert!(
        e.contains("warning") && e.contains("0 .. 200") && e.contains("--histogram"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    // A TF that meets the data says nothing.
    let good = dir.path().join("tf.json");
    let o = ok(&[
        "render",
        s(&store),
        "--tf",
        s(&good),
        "--size",
        "8x8",
        "-o",
        s(&png),
    ]);
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
}

#[test]
fn pofs_that_do_not_fit_warn_and_say_so_in_the_stats() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = scene(d);
    ok(&["pof", s(&store), "--tf", s(&tf), "--views", "6x6"]);
    let other = d.join("other.json");
    fs::write(
        &other,
        r#"{ "bases": [ { "opacity": [[40, 0.0], [120, 0.2], [255, 0.2]] } ] }"#,
    )
    .unwrap();
    let png = d.join("x.png");
    let stats = d.join("s.json");
    let render = |tf: &Path| {
        run(&[
            "render",
            s(&store),
            "--tf",
            s(tf),
            "--size",
            "8x8",
            "-o",
            s(&png),
            "--stats",
            s(&stats),
        ])
    };
    // (the cull mode, the POF file culled with)
    let cull = || -> (String, serde_json::Value) {
        let v: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(&stats).unwrap()).unwrap();
        (v["cull"].as_str().unwrap().to_string(), v["pof"].clone())
    };
    let family = pofvol::pof::family_path(&store, &pofvol::tf::TfFamily::load(&tf).unwrap());
    let pof_file = serde_json::Value::from(s(&family));
    let o = render(&tf);
    assert!(
        o.status.success() && stderr(&o).is_empty(),
        "{}",
        stderr(&o)
    );
    assert_eq!(cull(), ("feedback".into(), pof_file.clone()));
    // Another TF family has no POFs of its own: rendered without, nothing to warn of.
    let o = render(&other);
    assert!(
        o.status.success() && stderr(&o).is_empty(),
        "{}",
        stderr(&o)
    );
    assert_eq!(cull(), ("feedback".into(), serde_json::Value::Null));
    // An old store's single POF file, computed for the first TF: it does not fit the
    // other; rendered without it, and said.
    fs::copy(&family, d.join("v.store.pof")).unwrap();
    let o = render(&other);
    assert!(o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("warning") && e.contains("not using them") && e.contains(".pof"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    assert_eq!(cull(), ("feedback".into(), serde_json::Value::Null));
    // A corrupt POF file: the same.
    let mut b = fs::read(&family).unwrap();
    b.truncate(b.len() / 2);
    fs::write(&family, b).unwrap();
    let o = render(&tf);
    assert!(o.status.success());
    assert!(stderr(&o).contains("not using them"), "{}", stderr(&o));
    // The coarse levels' files are intact and may still be used; the damaged one never.
    let (mode, used) = cull();
    assert_eq!(mode, "feedback");
    assert_ne!(used, pof_file);
}

#[test]
fn render_summary_on_request_and_quiet_when_piped() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let png = dir.path().join("x.png");
    let base = [
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "--size",
        "16x16",
        "-o",
        s(&png),
    ];
    // stderr is a pipe here: no summary.
    let o = ok(&base);
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
    let with: Vec<&str> = base
        .iter()
        .copied()
        .chain(["--summary", "--frames", "3"])
        .collect();
    let e = stderr(&ok(&with));
    assert_eq!(e.lines().count(), 1, "{e}");
    for m in [
        "x.png",
        "16x16",
        "cull feedback",
        "culled",
        "3 warm frames: median",
    ] {
        assert!(e.contains(m), "summary should mention {m:?}: {e}");
    }
    let quiet: Vec<&str> = base.iter().copied().chain(["-q"]).collect();
    assert!(stderr(&ok(&quiet)).is_empty());
}

#[test]
fn stats_record_what_they_describe() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    ok(&["pof", s(&store), "--tf", s(&tf), "--views", "6x6"]);
    let png = dir.path().join("x.png");
    let stats = dir.path().join("s.json");
    ok(&[
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "--size",
        "24x16",
        "-o",
        s(&png),
        "--stats",
        s(&stats),
        "--theta",
        "60",
        "--phi",
        "-30",
        "--k",
        "0.5,2",
        "--threshold",
        "0.9",
        "--step",
        "0.75",
        "--zoom",
        "1.5",
        "--frames",
        "2",
    ]);
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["theta"], 60.0);
    assert_eq!(v["phi"], -30.0);
    assert_eq!(v["size"], "24x16");
    assert_eq!(v["tf"], s(&tf));
    assert_eq!(v["k"], serde_json::json!([0.5, 2.0]));
    assert_eq!(v["threshold"], 0.9);
    assert_eq!(v["step"], 0.75);
    assert_eq!(v["zoom"], 1.5);
    assert_eq!(v["cull"], "feedback");
    let family = pofvol::pof::family_path(&store, &pofvol::tf::TfFamily::load(&tf).unwrap());
    assert_eq!(v["pof"], s(&family));
    assert_eq!(v["frames"], 2);
    // One vocabulary: every brick is empty, off-screen, culled or visible; visible ones are
    // cast or terminated.
    let u = |k: &str| v[k].as_u64().unwrap_or_else(|| panic!("{k} in {v}"));
    assert_eq!(
        u("bricks_empty") + u("bricks_offscreen") + u("bricks_culled") + u("bricks_visible"),
        u("bricks_total")
    );
    assert_eq!(u("bricks_cast"), u("bricks_visible"));
    assert_eq!(
        u("bricks_culled_pof") + u("bricks_culled_feedback") + u("bricks_terminated"),
        u("bricks_culled")
    );
    assert!(u("bricks_cast") > 0);
    // Each warm stage's median lies within the warm frames' times (a stage is part of a
    // frame), and casting, which every frame here does, took some.
    let f = |x: &serde_json::Value| x.as_f64().unwrap_or_else(|| panic!("{x} in {v}"));
    let stages = &v["warm_stages"];
    for stage in [
        "ms_order",
        "ms_cull",
        "ms_io",
        "ms_io_wait",
        "ms_raycast",
        "ms_composite",
    ] {
        let t = f(&stages[stage]);
        assert!(t >= 0.0 && t <= f(&v["ms_max"]), "{stage} {t} in {v}");
    }
    assert!(f(&stages["ms_raycast"]) > 0.0, "{v}");
}

#[test]
fn info_tf_counts_the_bricks_pof_computes() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let o = ok(&["info", s(&store), "--json", "--tf", s(&tf)]);
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let o = ok(&["pof", s(&store), "--tf", s(&tf), "--views", "4x4", "--json"]);
    let pof: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["bricks_nonempty_under_tf"], pof["bricks"]);
    // The contract's fields keep their meaning: constant bricks.
    assert_eq!(info["bricks_constant"], info["bricks_empty"]);
    let u = |k: &str| info[k].as_u64().unwrap();
    assert_eq!(u("bricks_empty") + u("bricks_nonempty"), u("bricks_total"));
    // Here the empty bricks are the air ones: constant 0, outside every basis.
    assert_eq!(info["bricks_constant"], info["bricks_empty_under_tf"]);
    // 64 bricks of 8³, the air ones constant; the ball's are not.
    assert_eq!(info["bricks_total"], 64);
    let nonempty = u("bricks_nonempty_under_tf");
    assert!((8..64).contains(&nonempty), "{info}");
}

#[test]
fn info_histogram_counts_every_voxel_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 20×12×9 u16, value = x + 20·y (0..239, each z-layer the same): bricks of 8 with an
    // apron, partial at the edges, so apron voxels counted twice would show.
    let (nx, ny, nz) = (20usize, 12usize, 9usize);
    let mut b = Vec::new();
    for _z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                b.extend_from_slice(&((x + nx * y) as u16).to_le_bytes());
            }
        }
    }
    let raw = d.join("r_20x12x9_uint16.raw");
    fs::write(&raw, b).unwrap();
    let store = d.join("r.store");
    ok(&["convert", s(&raw), "-o", s(&store), "--brick", "8"]);
    let o = ok(&["info", s(&store), "--json", "--histogram", "--bins", "4"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let counts: Vec<u64> = serde_json::from_value(v["histogram"]["counts"].clone()).unwrap();
    // Bins of width 239/4 = 59.75 over 0..239: values 0..59, 60..119, 120..179, 180..239,
    // each 60 values × 9 layers.
    assert_eq!(counts, vec![540, 540, 540, 540]);
    let p50 = v["percentiles"]["p50"].as_f64().unwrap();
    assert!((p50 - 119.5).abs() < 1.0, "{v}");
    let p1 = v["percentiles"]["p1"].as_f64().unwrap();
    assert!((p1 - 2.4).abs() < 1.0, "{v}");
    let p99 = v["percentiles"]["p99"].as_f64().unwrap();
    assert!((p99 - 236.6).abs() < 1.0, "{v}");
    let text = String::from_utf8(ok(&["info", s(&store), "--histogram"]).stdout).unwrap();
    assert!(
        text.contains("percentiles 1%:") && text.contains("99%:"),
        "{text}"
    );
}

#[test]
fn up_turns_the_image_and_zoom_magnifies() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = scene(d);
    let render = |name: &str, extra: &[&str]| {
        let out = d.join(name);
        let mut a = vec![
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "--size",
            "32x32",
            "-o",
            s(&out),
        ];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["--cull", "none"]);
        ok(&a);
        read_pfm(&out)
    };
    // From the front (eye at −y), +z up: the blob (high z, towards +x) is top right.
    let (w, h, base) = render("base.pfm", &[]);
    let (cx, cy) = centroid(w, &base);
    assert!(
        cy < h as f64 / 2.0 - 3.0 && cx > w as f64 / 2.0 + 2.0,
        "({cx}, {cy})"
    );
    // --up 0 0 -1 turns the image half a turn: the same pixels, rotated.
    let (_, _, flipped) = render("up.pfm", &["--up", "0", "0", "-1"]);
    for y in 0..h {
        for x in 0..w {
            let (a, b) = (base[y * w + x], flipped[(h - 1 - y) * w + (w - 1 - x)]);
            for c in 0..3 {
                assert!(
                    (a[c] - b[c]).abs() < 1e-4,
                    "pixel ({x}, {y}): {a:?} vs {b:?}"
                );
            }
        }
    }
    // --up 1 0 0: +x is up, so the blob is at the top; image right is then −z (up × d).
    let (_, _, side) = render("side.pfm", &["--up", "1", "0", "0"]);
    let (sx, sy) = centroid(w, &side);
    assert!(
        sy < h as f64 / 2.0 - 2.0 && sx < w as f64 / 2.0 - 3.0,
        "({sx}, {sy})"
    );
    // --zoom 2 magnifies about the centre: the blob twice as far from it.
    let (_, _, zoomed) = render("zoom.pfm", &["--zoom", "2"]);
    let (zx, zy) = centroid(w, &zoomed);
    let c = w as f64 / 2.0;
    let ratio =
        ((zx - c).powi(2) + (zy - c).powi(2)).sqrt() / ((cx - c).powi(2) + (cy - c).powi(2)).sqrt();
    assert!((ratio - 2.0).abs() < 0.25, "zoom ratio {ratio}");
}

#[test]
fn named_views_need_an_orientation() {
    let dir = tempfile::tempdir().unwrap();
    let (store, tf) = scene(dir.path());
    let png = dir.path().join("x.png");
    fails(
        &[
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "-o",
            s(&png),
            "--view",
            "anterior",
        ],
        &["--view anterior", "orientation", "--up"],
    );
    assert!(!png.exists());
}

#[test]
fn background_and_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (store, tf) = scene(d);
    let png = d.join("x.png");
    let pfm = d.join("x.pfm");
    let base = [
        "render",
        s(&store),
        "--tf",
        s(&tf),
        "--size",
        "16x16",
        "-o",
        s(&png),
        "--float",
        s(&pfm),
    ];
    let with = |extra: &[&'static str]| base.iter().chain(extra).copied().collect::<Vec<_>>();
    // Default: RGB over black.
    ok(&base);
    let (w, _, ch, px) = read_png(&png);
    assert_eq!(ch, 3);
    assert_eq!(&px[..3], &[0, 0, 0], "corner is background");
    let centre = (8 * w + 8) * 3;
    let over_black = [px[centre], px[centre + 1], px[centre + 2]];
    // Transparent: RGBA, the corner's alpha 0, the centre's the image's opacity.
    ok(&with(&["--background", "0", "0", "0", "0"]));
    let (_, _, ch, px) = read_png(&png);
    assert_eq!(ch, 4);
    assert_eq!(px[3], 0, "corner transparent");
    let a = px[(8 * w + 8) * 4 + 3];
    assert!(a > 0, "centre has opacity");
    assert!(a < 250, "the centre is partly transparent: {a}");
    // Straight colour × alpha = the premultiplied colour over black (to rounding).
    let c = px[(8 * w + 8) * 4 + 2] as f64 * a as f64 / 255.0;
    assert!(
        (c - over_black[2] as f64).abs() <= 1.5,
        "{c} vs {}",
        over_black[2]
    );
    // Opaque white: RGB, the corner white, the centre the colour plus (1 − α)·white.
    ok(&with(&["--background", "1", "1", "1"]));
    let (_, _, ch, px) = read_png(&png);
    assert_eq!(ch, 3);
    assert_eq!(&px[..3], &[255, 255, 255]);
    let expect = over_black[0] as f64 + (255.0 - a as f64);
    assert!(
        (px[centre] as f64 - expect).abs() <= 1.5,
        "{} vs {expect}",
        px[centre]
    );
}

/// A NIfTI-1 file of the scene's voxels whose sform says k runs towards the feet
/// (srow_z = [0, 0, −1]) and j towards the front: superior is world −z.
fn nifti_of(raw: &Path, out: &Path) {
    let srow = [
        [1f32, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0, 31.0],
    ];
    common::binary::write_nifti_u8(out, [32, 32, 32], &fs::read(raw).unwrap(), srow);
}

#[test]
fn named_views_follow_the_nifti_orientation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (_, tf) = scene(d);
    let nii = d.join("head.nii");
    nifti_of(&d.join("v_32x32x32_uint8.raw"), &nii);
    let store = d.join("head.store");
    ok(&["convert", s(&nii), "-o", s(&store), "--brick", "8"]);
    let info = String::from_utf8(ok(&["info", s(&store)]).stdout).unwrap();
    assert!(info.contains("--view works"), "{info}");
    let render = |name: &str, extra: &[&str]| {
        let out = d.join(name);
        let mut a = vec![
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "--size",
            "24x24",
            "-o",
            s(&out),
        ];
        a.extend_from_slice(extra);
        ok(&a);
        read_pfm(&out).2
    };
    // The sform flips one axis (k towards the feet), so the world is the patient mirrored:
    // a named view is the explicit camera's image mirrored left to right (tests/named_views.rs
    // checks which side is which).
    let mirrored = |px: Vec<[f32; 3]>| -> Vec<[f32; 3]> {
        px.chunks(24)
            .flat_map(|row| row.iter().rev().copied())
            .collect()
    };
    // Anterior: the eye at the patient's front (+y), head (world −z) up.
    let named = render("a.pfm", &["--view", "anterior"]);
    let explicit = render(
        "b.pfm",
        &["--theta", "90", "--phi", "90", "--up", "0", "0", "-1"],
    );
    assert_eq!(named, mirrored(explicit));
    let (_, cy) = centroid(24, &named);
    // The blob sits at high k, towards the feet: low in the image.
    assert!(cy > 12.0 + 2.0, "{cy}");
    // Superior: from above the head (world −z), the face (+y) up.
    let named = render("c.pfm", &["--view", "superior"]);
    let explicit = render(
        "d.pfm",
        &["--theta", "180", "--phi", "0", "--up", "0", "1", "0"],
    );
    assert_eq!(named, mirrored(explicit));
    // Converting a raw file over it removes the stale orientation.
    ok(&[
        "convert",
        s(&d.join("v_32x32x32_uint8.raw")),
        "-o",
        s(&store),
        "--brick",
        "8",
    ]);
    let png = d.join("x.png");
    fails(
        &[
            "render",
            s(&store),
            "--tf",
            s(&tf),
            "-o",
            s(&png),
            "--view",
            "left",
        ],
        &["orientation"],
    );
}
