//! A scene's frame by whichever renderer the scene asks for — the f64 reference
//! (post-classified, or pre-integrated) or the casters — with its stats complete: what
//! every front end calls, so none picks a renderer or finishes stats itself.

use crate::error::{Error, Result};
use crate::image::Image;
use crate::raycast::reference::{render_reference_jittered, DenseVolume, ReferenceShot};
use crate::raycast::reference_preint::{render_reference_preint, PreintSegments};
use crate::scene::Scene;
use crate::setting::Setting;
use crate::stats::FrameStats;
use crate::tf::{BasisTables, Classify, PreintBases, TableAxis, WeightedFamily};
use serde_json::json;
use std::time::Instant;

/// A rendered frame of a scene.
pub struct SceneFrame {
    /// The image at the scene's size (box-filtered when supersampled).
    pub image: Image,
    /// How it was rendered, and its figures.
    pub report: FrameReport,
    /// The classification the scene's setting resolved to for this frame, which the frame
    /// may not have used (`FrameReport::classify`): the shaded reference classifies post.
    pub classify_wanted: Classify,
}

/// How a scene's frame was rendered.
pub enum FrameReport {
    /// By the f64 reference.
    Reference {
        /// Its classification.
        classify: Classify,
        /// Its sample distance.
        step: f64,
        /// Milliseconds, the dense volume's load included.
        ms: f64,
    },
    /// By the casters: the first frame's stats (complete: cache counts and imbalance
    /// included), then those of the warm frames rendered after it.
    Cast {
        /// Its classification (`Post` or `Pre`).
        classify: Classify,
        /// The first frame (boxed: the stats are far larger than the reference's figures).
        first: Box<FrameStats>,
        /// The warm frames.
        warm: Vec<FrameStats>,
    },
}

impl FrameReport {
    /// The classification the frame used.
    pub fn classify(&self) -> Classify {
        match self {
            FrameReport::Reference { classify, .. } | FrameReport::Cast { classify, .. } => {
                *classify
            }
        }
    }

    /// The frame's stats as the contract's JSON (`render --stats`): the first frame's
    /// figures, and with warm frames their count, times and each stage's median.
    pub fn to_json(&self, threads: usize) -> serde_json::Value {
        let classify = classify_name(self.classify());
        match self {
            FrameReport::Reference {
                classify: Classify::Post | Classify::Auto,
                ms,
                ..
            } => {
                json!({"reference": true, "classify": classify, "ms_total": ms, "ms_first": ms, "threads": threads})
            }
            FrameReport::Reference { step, ms, .. } => {
                json!({"reference": true, "classify": classify, "step": step, "ms_total": ms, "ms_first": ms, "threads": threads})
            }
            FrameReport::Cast { first, warm, .. } => {
                let mut v = serde_json::to_value(&**first).expect("stats serialise");
                v["ms_first"] = first.ms_total.into();
                v["classify"] = classify.into();
                add_warm_fields(&mut v, &warm.iter().collect::<Vec<_>>(), CAST_STAGES);
                v
            }
        }
    }
}

/// A frame stage's name in `warm_stages`, and its time in a frame's stats.
pub(crate) type Stage = (&'static str, fn(&FrameStats) -> f64);

/// The stages of a frame by the casters in one process.
const CAST_STAGES: &[Stage] = &[
    ("ms_order", |s| s.ms_order),
    ("ms_cull", |s| s.ms_cull),
    ("ms_io", |s| s.ms_io),
    ("ms_io_wait", |s| s.ms_io_wait),
    ("ms_raycast", |s| s.ms_raycast),
    ("ms_composite", |s| s.ms_composite),
];

/// With warm frames, their fields of a frame's stats: their count, their times' median,
/// least and most, and where a warm frame's time goes: each of `stages`' median over them.
pub(crate) fn add_warm_fields(v: &mut serde_json::Value, warm: &[&FrameStats], stages: &[Stage]) {
    if warm.is_empty() {
        return;
    }
    let median = |stage: fn(&FrameStats) -> f64| {
        let mut t: Vec<f64> = warm.iter().map(|s| stage(s)).collect();
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let times: Vec<f64> = warm.iter().map(|s| s.ms_total).collect();
    v["frames"] = warm.len().into();
    v["ms_median"] = median(|s| s.ms_total).into();
    v["ms_min"] = times.iter().copied().fold(f64::INFINITY, f64::min).into();
    v["ms_max"] = times.iter().copied().fold(0.0, f64::max).into();
    v["warm_stages"] = stages
        .iter()
        .map(|&(name, stage)| (name.to_string(), median(stage).into()))
        .collect::<serde_json::Map<_, _>>()
        .into();
}

/// The stats' name of a resolved classification.
pub fn classify_name(c: Classify) -> &'static str {
    match c {
        Classify::Post | Classify::Auto => "post",
        Classify::Pre => "pre",
        Classify::PreAttenuated => "pre-attenuated",
    }
}

impl Scene {
    /// Renders the scene's frame by the renderer it asks for, and with the casters
    /// `warm_frames` more frames after it (their stats in the report). Run it inside the
    /// thread pool the frame should use.
    pub fn render_frame(&self, warm_frames: usize) -> Result<SceneFrame> {
        // Auto's choice for this frame (the renderer's); the shaded reference is post only.
        let wanted = self.renderer.classification(&self.k, &self.settings)?;
        let classify = if self.reference && self.settings.shade {
            Classify::Post
        } else {
            wanted
        };
        let (image, report) = if self.reference {
            self.render_reference(classify)?
        } else {
            let (image, first) = self
                .renderer
                .render(&self.camera, &self.k, &self.settings)?;
            let warm = (0..warm_frames)
                .map(|_| {
                    self.renderer
                        .render(&self.camera, &self.k, &self.settings)
                        .map(|(_, s)| s)
                })
                .collect::<Result<Vec<_>>>()?;
            let classify = match classify {
                Classify::Post | Classify::Auto => Classify::Post,
                _ => Classify::Pre,
            };
            let first = Box::new(first);
            (
                image,
                FrameReport::Cast {
                    classify,
                    first,
                    warm,
                },
            )
        };
        Ok(SceneFrame {
            image: self.finish(image),
            report,
            classify_wanted: wanted,
        })
    }

    /// The f64 reference's frame, classified by `classify`.
    fn render_reference(&self, classify: Classify) -> Result<(Image, FrameReport)> {
        let t = Instant::now();
        let s = &self.settings;
        let vol = DenseVolume::load(
            self.renderer.store(),
            WeightedFamily::new(&self.tf, &self.k),
        )?;
        let image = if classify == Classify::Post {
            let shot = ReferenceShot {
                vol: &vol,
                member: WeightedFamily::new(&self.tf, &self.k),
                camera: &self.camera,
                spacing: self.renderer.spacing(),
                step: s.step,
            };
            render_reference_jittered(&shot, s.shade, s.clip.as_ref(), s.jitter)
        } else {
            if s.clip.is_some() {
                return Err(Error::setting(
                    Setting::Clip,
                    "not yet with pre-integrated classification (the post-classified \
                     reference clips)",
                ));
            }
            let axis = TableAxis::for_store(self.renderer.store().header());
            let table = PreintBases::new(&BasisTables::new(&self.tf, axis)).combine(&self.k);
            render_reference_preint(
                &vol,
                &table,
                axis,
                &self.camera,
                self.renderer.spacing(),
                s.step,
                PreintSegments::FromEntry {
                    attenuated: classify == Classify::PreAttenuated,
                    jitter: s.jitter,
                },
            )
        };
        let ms = t.elapsed().as_secs_f64() * 1e3;
        Ok((
            image,
            FrameReport::Reference {
                classify,
                step: s.step,
                ms,
            },
        ))
    }
}
