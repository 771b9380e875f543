//! `pofvol tf suggest` places a starting TF on a store's own values, so a scan nobody
//! wrote a TF for renders at once: on the phantom its surface lies between air and skin and
//! its dense part between soft tissue and bone; a volume of one value is an error.

mod common;

use common::binary::{fails, ok, read_pfm, s};
use common::*;

#[test]
fn a_suggested_tf_shows_the_phantoms_surface_and_bone() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let store = d.join("p.store");
    ok(&[
        "synth",
        "-o",
        s(&store),
        "--dims",
        "40",
        "40",
        "40",
        "--levels",
        "0",
    ]);
    let tf = d.join("my.json");
    let out = ok(&["tf", "suggest", s(&store), "-o", s(&tf)]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains(s(&tf)) && said.contains("--k 0,1"), "{said}");
    let family = pofvol::tf::TfFamily::load(&tf).unwrap();
    // The phantom: air below 200, skin and soft tissue 1000–1150, bone 1600–2600.
    let surface = &family.bases[0];
    assert!(
        surface.sigma_at(150.0) == 0.0 && surface.sigma_at(1050.0) > 0.0,
        "{said}"
    );
    let dense = &family.bases[1];
    assert!(
        dense.sigma_at(1100.0) == 0.0 && dense.sigma_at(2200.0) > 0.0,
        "{said}"
    );
    // It renders something at once, and the dense part alone too.
    for k in [None, Some("0,1")] {
        let pfm = d.join("i.pfm");
        let mut args = vec!["render", s(&store), "--tf", s(&tf), "--size", "48x48", "-q"];
        args.extend(["-o", s(&pfm), "--force"]);
        if let Some(k) = k {
            args.extend(["--k", k]);
        }
        ok(&args);
        let (_, _, px) = read_pfm(&pfm);
        let lit = px.iter().filter(|p| p.iter().any(|&c| c > 0.05)).count();
        assert!(lit > 48 * 48 / 8, "--k {k:?}: {lit} pixels lit");
    }
    // One value: nothing to place a TF on.
    let flat = analytic_store(d, [20, 20, 20], 16, |_, _, _| 7.0);
    fails(
        &["tf", "suggest", s(&flat), "-o", s(&d.join("flat.json"))],
        &["one value"],
    );
    assert!(!d.join("flat.json").exists());
}
