//! `pofvol pof`.

use super::output_guard::{Kind, Plan};
use super::util::{check_output, in_pool, progress_bar};
use crate::out::say;
use crate::values::EncodingArg;
use clap::Args;
use pofvol::classes;
use pofvol::distributed::exchange::{round, Transport};
use pofvol::distributed::split::Split;
use pofvol::error::{Error, Result};
use pofvol::pof::{self, AllHere, Encoding, PofOptions, RecordShare, ViewGrid};
use pofvol::tf::TfFamily;
use pofvol::threads::worker_threads;
use pofvol_bricks::Store;
use std::path::PathBuf;
use std::sync::Mutex;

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
    /// 0 into OUTPUT itself). Default 0: every level. Above 0 the classified coarse levels
    /// are not computed: they are made from level 0, the read this option is there to skip
    /// (coarse levels are then drawn by their value means).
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
    let n = worker_threads(a.threads)?;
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
    // The classified coarse levels go beside the family's POFs (a store with levels, when
    // level 0 is read anyway: they are computed from it).
    let classes_path = (store.levels() > 1 && a.min_level == 0).then(|| pof::classes_path(&out));
    level_paths
        .iter()
        .chain(&classes_path)
        .fold(plan, |plan, p| plan.output("-o", p, Kind::Pof))
        .check()?;
    let mut summaries = Vec::new();
    for level in a.min_level..store.levels() {
        let bar = progress_bar(store.level_grid(level).len() as u64, "pof");
        let path = pof::level_path(&out, level);
        let share: Box<dyn RecordShare> = match crate::cluster::transport() {
            Some(t) => Box::new(RankShare::new(t, &store, level)?),
            None => Box::new(AllHere),
        };
        let summary = in_pool(n, || {
            pof::precompute_level_shared(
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
                &*share,
            )
        })??;
        bar.finish_and_clear();
        summaries.push(summary);
    }
    crate::cluster::rounds_done();
    if !crate::cluster::is_root() {
        return Ok(());
    }
    let classes = match &classes_path {
        Some(path) => {
            let total = (1..store.levels())
                .map(|l| store.level_grid(l).len() as u64)
                .sum();
            let bar = progress_bar(total, "classes");
            let summary = in_pool(n, || {
                classes::compute(&store, &tf, path, &|d, n| {
                    bar.set_length(n);
                    bar.set_position(d)
                })
            })??;
            bar.finish_and_clear();
            Some(summary)
        }
        None => None,
    };
    // The finest level computed speaks for the command (the contract's fields); every
    // level's summary follows under "levels".
    let first = &summaries[0];
    if a.json {
        let mut v = serde_json::to_value(first).expect("JSON");
        v["levels"] = serde_json::to_value(&summaries).expect("JSON");
        if let Some(c) = &classes {
            v["classes"] = serde_json::to_value(c).expect("JSON");
        }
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
        if let Some(c) = &classes {
            say!(
                "{}: classified levels 1..{}: {} coarse bricks ({} non-empty) in {:.2} s, {} bytes",
                c.path,
                store.levels() - 1,
                c.bricks,
                c.nonempty,
                c.seconds,
                c.bytes
            )?;
        }
    }
    Ok(())
}

/// The records of a POF file shared out over the MPI ranks: each computes those of the
/// bricks it owns (`Split`, as a sort-last frame's), rank 0 gathers every slab's and
/// writes the file: the bytes one process writes.
struct RankShare<'t> {
    t: &'t (dyn Transport + Sync),
    /// Whether this rank computes each brick id of the level.
    mine: Vec<bool>,
    /// A gathered slab on rank 0, between the round and `gather`'s return.
    slab: Mutex<Vec<Vec<u8>>>,
}

impl<'t> RankShare<'t> {
    fn new(t: &'t (dyn Transport + Sync), store: &Store, level: usize) -> Result<RankShare<'t>> {
        let split = Split::new(store, t.size(), store.header().curve);
        let n = store.level_grid(level).len() as u32;
        let mine = (0..n)
            .map(|id| Ok(split.owner(store, level as u8, id)? as usize == t.rank()))
            .collect::<Result<Vec<bool>>>()?;
        Ok(RankShare {
            t,
            mine,
            slab: Mutex::new(Vec::new()),
        })
    }
}

impl RecordShare for RankShare<'_> {
    fn computes(&self, id: u32) -> bool {
        self.mine[id as usize]
    }

    fn writes(&self) -> bool {
        self.t.rank() == 0
    }

    fn gather(&self, mine: Result<Vec<(u32, Vec<u8>)>>, slab_len: usize) -> Result<Vec<Vec<u8>>> {
        let mine = mine.map_err(crate::setting_flags::named).map(|recs| {
            let mut b = Vec::new();
            for (place, r) in recs {
                b.extend_from_slice(&place.to_le_bytes());
                b.extend_from_slice(&(r.len() as u64).to_le_bytes());
                b.extend_from_slice(&r);
            }
            b
        });
        round(self.t, mine, |all| {
            let mut slots: Vec<Option<Vec<u8>>> = vec![None; slab_len];
            for (rank, mut b) in all.iter().map(Vec::as_slice).enumerate() {
                let bad = || Error::new(format!("rank {rank}"), "malformed POF records");
                while !b.is_empty() {
                    if b.len() < 12 {
                        return Err(bad());
                    }
                    let place = u32::from_le_bytes(b[..4].try_into().unwrap()) as usize;
                    let len = u64::from_le_bytes(b[4..12].try_into().unwrap()) as usize;
                    let rec = b.get(12..12 + len).ok_or_else(bad)?;
                    *slots.get_mut(place).ok_or_else(bad)? = Some(rec.to_vec());
                    b = &b[12 + len..];
                }
            }
            let recs = slots
                .into_iter()
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| Error::msg("a brick's POF record came from no rank"))?;
            *self.slab.lock().unwrap() = recs;
            Ok(Vec::new())
        })
        .map_err(crate::cluster::settled)?;
        Ok(std::mem::take(&mut *self.slab.lock().unwrap()))
    }
}
