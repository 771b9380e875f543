//! Temporaries a killed writer left beside a store, which `info` and `verify` warn of.

/// Warns of temporaries beside `store` (of it, its POF files, its side files) that a writer
/// killed outright left: hidden, and as large as what was being written. The next write of
/// the same file removes them; the warning says so, and how much space they hold.
pub(super) fn warn_of_stale_temporaries(store: &std::path::Path) {
    let Some(name) = store.file_name().and_then(|n| n.to_str()) else {
        return;
    };
    let dir = store.parent().unwrap_or(std::path::Path::new(""));
    let stale = pofvol_bricks::atomic::stale_temporaries(dir, name);
    if stale.is_empty() {
        return;
    }
    let bytes: u64 = stale
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum();
    let names: Vec<String> = stale.iter().map(|p| p.display().to_string()).collect();
    eprintln!(
        "pofvol: warning: {} temporary file(s) of {bytes} bytes left by interrupted runs \
         (safe to delete; the next write of the same file removes them): {}",
        stale.len(),
        names.join(", ")
    );
}
