//! Reads a source volume through `open_source` in slabs of 16 Z-slices, as `convert` does,
//! and prints the read throughput alone (no bricking, no compression):
//! `cargo run --release -p pofvol-bricks --example read_source -- INPUT`.

use pofvol_bricks::{open_source, SourceOverrides};
use std::time::Instant;

fn main() {
    let Some(input) = std::env::args().nth(1) else {
        eprintln!("usage: read_source INPUT");
        std::process::exit(2);
    };
    let path = std::path::Path::new(&input);
    let started = Instant::now();
    let mut src = match open_source(path, &SourceOverrides::default()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let info = src.info().clone();
    let slice = info.slice_bytes().expect("slice size") as usize;
    let mut buf = vec![0u8; slice * 16];
    let mut z = 0u64;
    while z < info.dims[2] {
        let n = (info.dims[2] - z).min(16) as usize;
        if let Err(e) = src.read_slices(&mut buf[..n * slice]) {
            eprintln!("{e}");
            std::process::exit(2);
        }
        z += n as u64;
    }
    let secs = started.elapsed().as_secs_f64();
    let mb = info.volume_bytes().expect("volume size") as f64 / 1e6;
    println!(
        "{}: {} {}x{}x{} {}, {mb:.1} MB in {secs:.2} s: {:.1} MB/s",
        input,
        src.format().name(),
        info.dims[0],
        info.dims[1],
        info.dims[2],
        info.dtype,
        mb / secs
    );
}
