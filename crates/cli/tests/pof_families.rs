//! POF files are kept per TF family: a second `pof` with another family never replaces the
//! first's, each render finds its own family's files, `info` lists every file and the TF
//! it fits, `pyramid` leaves level-0 POFs valid, and an old store's `STORE.pof` still reads.

mod common;

use common::binary::{ok, s};
use std::fs;
use std::path::{Path, PathBuf};

/// A 48³ u8 volume, a shell (150) around a core (220), with `levels` levels; two TFs of
/// different bases (one sees the shell, the other the core).
fn scene(dir: &Path, levels: &str) -> (PathBuf, PathBuf, PathBuf) {
    let n = 48usize;
    let mut v = vec![0u8; n * n * n];
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let r = [x, y, z]
                    .iter()
                    .map(|&c| (c as f64 - 23.5).powi(2))
                    .sum::<f64>()
                    .sqrt();
                v[(z * n + y) * n + x] = if r < 8.0 {
                    220
                } else if r < 18.0 {
                    150
                } else {
                    0
                };
            }
        }
    }
    let raw = dir.join("s_48x48x48_uint8.raw");
    fs::write(&raw, v).unwrap();
    let store = dir.join("s.store");
    ok(&[
        "convert",
        s(&raw),
        "-o",
        s(&store),
        "--brick",
        "8",
        "--levels",
        levels,
    ]);
    let tf = |name: &str, lo: u32, hi: u32| {
        let p = dir.join(format!("{name}.json"));
        fs::write(
            &p,
            format!(
                r#"{{ "bases": [ {{ "name": "{name}", "opacity": [[{lo}, 0.0], [{}, 0.8], [{hi}, 0.0]],
                  "color": [[0, 1.0, 1.0, 1.0], [255, 1.0, 1.0, 1.0]] }} ] }}"#,
                (lo + hi) / 2
            ),
        )
        .unwrap();
        p
    };
    (store, tf("shell", 120, 180), tf("core", 200, 240))
}

/// Renders with `tf`, POF culling, and returns (stderr, the stats' "pof").
fn render(store: &Path, tf: &Path, lod: &str) -> (String, serde_json::Value) {
    let dir = store.parent().unwrap();
    let stats = dir.join("stats.json");
    let o = ok(&[
        "render",
        s(store),
        "--tf",
        s(tf),
        "--size",
        "16x16",
        "--cull",
        "pof",
        "--lod",
        lod,
        "-o",
        s(&dir.join("x.png")),
        "--stats",
        s(&stats),
    ]);
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&stats).unwrap()).unwrap();
    (
        String::from_utf8_lossy(&o.stderr).into_owned(),
        v["pof"].clone(),
    )
}

fn family(store: &Path, tf: &Path) -> PathBuf {
    pofvol::pof::family_path(store, &pofvol::tf::TfFamily::load(tf).unwrap())
}

#[test]
fn two_families_live_side_by_side_and_each_render_finds_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let (store, shell, core) = scene(dir.path(), "auto");
    ok(&["pof", s(&store), "--tf", s(&shell), "--views", "6x6", "-q"]);
    let shell_file = family(&store, &shell);
    let first = fs::read(&shell_file).unwrap();
    ok(&["pof", s(&store), "--tf", s(&core), "--views", "6x6", "-q"]);
    let core_file = family(&store, &core);
    assert_ne!(shell_file, core_file);
    // The second `pof` left the first's files as they were.
    assert_eq!(fs::read(&shell_file).unwrap(), first);
    assert!(pofvol::pof::level_path(&shell_file, 1).exists());
    for (tf, file) in [(&shell, &shell_file), (&core, &core_file)] {
        let (e, pof) = render(&store, tf, "0");
        assert!(e.is_empty(), "{e}");
        assert_eq!(pof, s(file), "{}", tf.display());
    }
    // Other weights of the same family use the same files.
    let heavy = dir.path().join("heavy.json");
    let text = fs::read_to_string(&shell).unwrap();
    let body = text.trim_end().strip_suffix('}').unwrap();
    fs::write(&heavy, format!("{body}, \"weights\": [3.0] }}")).unwrap();
    assert_eq!(render(&store, &heavy, "0").1, s(&shell_file));
    // `info` lists every file, the TF bases each was computed for, and which fits --tf.
    let o = ok(&["info", s(&store), "--json", "--tf", s(&core)]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let files = v["pof_files"].as_array().unwrap();
    let levels = v["levels"].as_u64().unwrap() as usize;
    assert_eq!(files.len(), 2 * levels, "{v}");
    for f in files {
        let path = f["path"].as_str().unwrap();
        let of_core = path.starts_with(s(&core_file));
        assert_eq!(f["fits_tf"], of_core, "{f}");
        assert_eq!(f["tf_bases"], if of_core { "core" } else { "shell" }, "{f}");
        assert_eq!(f["fits_store"], true, "{f}");
    }
    let text = String::from_utf8(ok(&["info", s(&store)]).stdout).unwrap();
    assert!(
        text.contains(s(&shell_file))
            && text.contains(s(&core_file))
            && text.contains("TF bases core"),
        "{text}"
    );
}

#[test]
fn pyramid_keeps_level_0_pofs_and_old_stores_pof_file_still_reads() {
    let dir = tempfile::tempdir().unwrap();
    let (store, shell, _) = scene(dir.path(), "0");
    ok(&["pof", s(&store), "--tf", s(&shell), "--views", "6x6", "-q"]);
    let file = family(&store, &shell);
    ok(&["pyramid", s(&store)]);
    // The store was rewritten with levels; level 0's data, and so its POFs, are the same.
    let (e, pof) = render(&store, &shell, "0");
    assert!(e.is_empty(), "{e}");
    assert_eq!(pof, s(&file));
    let v: serde_json::Value =
        serde_json::from_slice(&ok(&["info", s(&store), "--json"]).stdout).unwrap();
    assert_eq!(v["pof_files"][0]["fits_store"], true, "{v}");
    // New data under the same name: the POFs no longer fit, and `info` says so.
    let raw = dir.path().join("s_48x48x48_uint8.raw");
    let mut bytes = fs::read(&raw).unwrap();
    bytes[48 * 48 * 24 + 48 * 24 + 24] = 1;
    fs::write(&raw, bytes).unwrap();
    ok(&[
        "convert",
        s(&raw),
        "-o",
        s(&store),
        "--brick",
        "8",
        "--levels",
        "0",
    ]);
    let v: serde_json::Value =
        serde_json::from_slice(&ok(&["info", s(&store), "--json"]).stdout).unwrap();
    assert_eq!(v["pof_files"][0]["fits_store"], false, "{v}");
    ok(&["pof", s(&store), "--tf", s(&shell), "--views", "6x6", "-q"]);
    // A store from before the keyed names: its one `STORE.pof` is found and used.
    // Its header as a version-1 writer made it: the store's length and index CRC at 40
    // and 48 where version 2 has the level's fingerprint.
    let legacy = pofvol::pof::legacy_path(&store);
    let mut b = fs::read(&file).unwrap();
    let head = fs::read(&store).unwrap();
    b[8..12].copy_from_slice(&1u32.to_le_bytes());
    b[40..48].copy_from_slice(&head[104..112]);
    b[48..52].copy_from_slice(&head[76..80]);
    b[76..124].fill(0);
    let crc = crc32fast::hash(&b[..124]);
    b[124..128].copy_from_slice(&crc.to_le_bytes());
    fs::write(&legacy, b).unwrap();
    fs::remove_file(&file).unwrap();
    let (e, pof) = render(&store, &shell, "0");
    assert!(e.is_empty(), "{e}");
    assert_eq!(pof, s(&legacy));
}
