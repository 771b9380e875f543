//! Where a store's POF files live: one set per TF family, side by side, so computing the
//! POFs of a second family never replaces the first's. A family's level-0 file is
//! `STORE.pof-<16 hex digits of the family's bases hash>` ([`family_path`]); the file of
//! pyramid level N is that name with `.lN` after it ([`level_path`]). Stores whose POFs were
//! computed before the files were keyed have `STORE.pof` ([`legacy_path`]), still read.

use crate::tf::TfFamily;
use std::path::{Path, PathBuf};

/// The level-0 POF file of TF family `tf` for the store at `store`:
/// `STORE.pof-<hash>`, the hash that of the bases' opacity points (not the weights, which
/// never need new POFs). The one place that maps a (store, family) to its files.
pub fn family_path(store: &Path, tf: &TfFamily) -> PathBuf {
    let mut s = store.as_os_str().to_owned();
    s.push(format!(".pof-{:016x}", tf.bases_hash()));
    PathBuf::from(s)
}

/// The classified coarse levels of the family whose level-0 POF file is `family`
/// (`family_path`'s, or a `-o` name): `family.classes`. The one place that names them, so
/// they go wherever the family's POFs go and are keyed by the same store and family.
pub fn classes_path(family: &Path) -> PathBuf {
    let mut s = family.as_os_str().to_owned();
    s.push(".classes");
    PathBuf::from(s)
}

/// The one POF file name of stores from before the keyed names: `STORE.pof`.
pub fn legacy_path(store: &Path) -> PathBuf {
    let mut s = store.as_os_str().to_owned();
    s.push(".pof");
    PathBuf::from(s)
}

/// The POF file of pyramid level `level` beside the level-0 file `base`: `base` itself for
/// level 0, `base.lN` for level N.
pub fn level_path(base: &Path, level: usize) -> PathBuf {
    if level == 0 {
        return base.to_path_buf();
    }
    let mut s = base.as_os_str().to_owned();
    s.push(format!(".l{level}"));
    PathBuf::from(s)
}

/// The level-0 POF path a render of `store` (of `levels` levels) with `tf` reads: the
/// family's own files when any level has one, else the legacy `STORE.pof` files when
/// there are any (checked against the family when opened), else the family's (absent).
pub fn find(store: &Path, levels: usize, tf: &TfFamily) -> PathBuf {
    let any = |base: &Path| (0..levels.max(1)).any(|l| level_path(base, l).exists());
    let own = family_path(store, tf);
    if any(&own) {
        return own;
    }
    let legacy = legacy_path(store);
    if any(&legacy) {
        return legacy;
    }
    own
}

/// Every POF file beside `store` by its name (keyed or legacy, any level), sorted, with
/// its level: what `info` lists. Names of other kinds (temporaries, side files) are not
/// taken.
pub fn beside(store: &Path) -> Vec<(PathBuf, usize)> {
    let Some(name) = store.file_name().and_then(|n| n.to_str()) else {
        return Vec::new();
    };
    let dir = match store.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(d) => d.to_path_buf(),
        None => PathBuf::from("."),
    };
    let Ok(read) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let prefix = format!("{name}.pof");
    let mut found: Vec<(PathBuf, usize)> = read
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let file = e.file_name().into_string().ok()?;
            let level = parse_suffix(file.strip_prefix(&prefix)?)?;
            Some((store.with_file_name(&file), level))
        })
        .collect();
    found.sort();
    found
}

/// The level of a POF file name after `STORE.pof`: `` or `-<16 hex>`, then `` (level 0)
/// or `.lN`; `None` for any other name.
fn parse_suffix(rest: &str) -> Option<usize> {
    let rest = match rest.strip_prefix('-') {
        Some(keyed) => {
            let (hex, tail) = keyed.split_at_checked(16)?;
            if !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
                return None;
            }
            tail
        }
        None => rest,
    };
    if rest.is_empty() {
        return Some(0);
    }
    let n = rest.strip_prefix(".l")?;
    if n.is_empty() || !n.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    n.parse().ok().filter(|&l| l > 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_to_their_levels() {
        assert_eq!(parse_suffix(""), Some(0));
        assert_eq!(parse_suffix(".l2"), Some(2));
        assert_eq!(parse_suffix("-0123456789abcdef"), Some(0));
        assert_eq!(parse_suffix("-0123456789abcdef.l3"), Some(3));
        for other in [
            ".l",
            ".l0",
            "-0123",
            "-0123456789abcdeg",
            ".json",
            ".l1.tmp-7",
            "x",
        ] {
            assert_eq!(parse_suffix(other), None, "{other}");
        }
    }
}
