//! `pofvol pof`.

use super::output_guard::{Kind, Plan};
use super::util::{in_pool, progress_bar, threads};
use crate::out::say;
use crate::values::EncodingArg;
use clap::Args;
use pofvol::error::{Error, Result};
use pofvol::pof::{self, Encoding, PofOptions, ViewGrid};
use pofvol::tf::TfFamily;
use pofvol_bricks::Store;
use std::path::PathBuf;

/// `pofvol pof`.
#[derive(Args, Debug)]
pub struct PofArgs {
    /// The store.
    pub store: PathBuf,
    /// Transfer-function family (JSON; the format is in docs/GUIDE.md).
    #[arg(long)]
    pub tf: PathBuf,
    /// Sample views as THETAxPHI.
    #[arg(long, default_value = "36x36")]
    pub views: String,
    /// table (exact minima per view) or poly (cubic in θ, φ, shifted down to stay conservative).
    #[arg(long, value_enum, default_value_t = EncodingArg::Table)]
    pub encoding: EncodingArg,
    /// Also store the paper's POF sets (the aggressive multi-basis estimate).
    #[arg(long)]
    pub sets: bool,
    /// Sub-footprints per side: S×S minima per view (1 = the paper's single minimum). [pofvol]
    #[arg(long, default_value_t = 2)]
    pub subdiv: usize,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output POF file [default: STORE.pof-<hash of the TF's bases> beside the store: one
    /// set of files per TF family, so the POFs of another family are kept]. [pofvol]
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// First pyramid level to compute: levels N.. of the store, each into OUTPUT.lN (level
    /// 0 into OUTPUT itself). Default 0: every level.
    #[arg(long, default_value_t = 0)]
    pub min_level: usize,
    /// With a ParaView preset as --tf: map its colour positions onto LO..HI. [pofvol]
    #[arg(long, num_args = 2, value_names = ["LO", "HI"], allow_negative_numbers = true)]
    pub range: Option<Vec<f64>>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Replace an existing output file of another kind (never a store, POF file, TF or
    /// scan). [pofvol]
    #[arg(long)]
    pub force: bool,
    /// No summary lines (errors and warnings still go to stderr).
    #[arg(short, long, conflicts_with = "json")]
    pub quiet: bool,
}

/// `pofvol pof`.
pub fn pof(a: PofArgs) -> Result<()> {
    let store = Store::open(&a.store)?;
    let tf = TfFamily::load_with_range(&a.tf, super::tf::range_pair(&a.range))?;
    let views = ViewGrid::parse(&a.views).ok_or_else(|| {
        Error::new(
            "--views",
            format!("'{}' is not THETAxPHI with each in 2..=360", a.views),
        )
    })?;
    let encoding: Encoding = a.encoding.into();
    let out = a
        .output
        .clone()
        .unwrap_or_else(|| pof::family_path(&a.store, &tf));
    check_output("-o", &out)?;
    let n = threads(a.threads)?;
    if a.min_level >= store.levels() {
        return Err(Error::new(
            "--min-level",
            format!("the store has levels 0..{}", store.levels() - 1),
        ));
    }
    let level_paths: Vec<PathBuf> = (a.min_level..store.levels())
        .map(|level| pof::level_path(&out, level))
        .collect();
    let plan = Plan::new(a.force)
        .input("STORE", &a.store)
        .input("--tf", &a.tf);
    level_paths
        .iter()
        .fold(plan, |plan, p| plan.output("-o", p, Kind::Pof))
        .check()?;
    let mut summaries = Vec::new();
    for level in a.min_level..store.levels() {
        let bar = progress_bar(store.level_grid(level).len() as u64, "pof");
        let path = pof::level_path(&out, level);
        let summary = in_pool(n, || {
            pof::precompute_level(
                &store,
                level,
                &tf,
                PofOptions {
                    views,
                    encoding,
                    sets: a.sets,
                    subdiv: a.subdiv,
                },
                &path,
                &|d, n| {
                    bar.set_length(n);
                    bar.set_position(d)
                },
            )
        })??;
        bar.finish_and_clear();
        summaries.push(summary);
    }
    // The finest level computed speaks for the command (the contract's fields); every
    // level's summary follows under "levels".
    let first = &summaries[0];
    if a.json {
        let mut v = serde_json::to_value(first).expect("JSON");
        v["levels"] = serde_json::to_value(&summaries).expect("JSON");
        say!("{}", serde_json::to_string_pretty(&v).expect("JSON"))?;
    } else if !a.quiet {
        for (level, summary) in (a.min_level..).zip(&summaries) {
            say!(
                "{}: level {level}: {} non-empty bricks x {} views x {} bases in {:.2} s ({:.0} brick-views/s), {} bytes",
                summary.path,
                summary.bricks,
                summary.views,
                summary.bases,
                summary.seconds,
                summary.brick_views_per_s,
                summary.bytes
            )?;
        }
    }
    Ok(())
}
