//! `pofvol pof`.

use super::util::{check_output, in_pool, progress_bar, threads};
use crate::cli::PofArgs;
use crate::error::{Error, Result};
use crate::pof::{self, Encoding, PofOptions, ViewGrid};
use crate::tf::TfFamily;
use pofvol_bricks::Store;

/// `pofvol pof`.
pub fn pof(a: PofArgs) -> Result<()> {
    let store = Store::open(&a.store)?;
    let tf = TfFamily::load(&a.tf)?;
    let views = ViewGrid::parse(&a.views).ok_or_else(|| {
        Error::new(
            "--views",
            format!("'{}' is not THETAxPHI with each in 2..=360", a.views),
        )
    })?;
    let encoding = match a.encoding.as_str() {
        "table" => Encoding::Table,
        "poly" => Encoding::Poly,
        o => {
            return Err(Error::new(
                "--encoding",
                format!("'{o}' is not table or poly"),
            ))
        }
    };
    let out = a
        .output
        .clone()
        .unwrap_or_else(|| pof::default_path(&a.store));
    check_output("-o", &out)?;
    let n = threads(a.threads)?;
    let bar = progress_bar(store.grid().len() as u64, "pof");
    let summary = in_pool(n, || {
        pof::precompute(
            &store,
            &tf,
            PofOptions {
                views,
                encoding,
                sets: a.sets,
                subdiv: a.subdiv,
            },
            &out,
            &|d, n| {
                bar.set_length(n);
                bar.set_position(d)
            },
        )
    })??;
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary).expect("JSON"));
    } else {
        println!(
            "{}: {} bricks x {} views x {} bases in {:.2} s ({:.0} brick-views/s), {} bytes",
            summary.path,
            summary.bricks,
            summary.views,
            summary.bases,
            summary.seconds,
            summary.brick_views_per_s,
            summary.bytes
        );
    }
    Ok(())
}
