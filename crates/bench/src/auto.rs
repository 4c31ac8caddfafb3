//! Section "auto" (issue 15): `--level auto` against every fixed budget, and the default
//! configuration (`render`/`view` with no level, bound or method flags: `hybrid`, the
//! view-dependent chunks, auto) against the best exact method, end to end (pipelined), on the
//! largest generated terrain along two paths: the benchmark's flyover and a low pass just
//! above the highest peak, looking at the horizon (long grazing rays, most of the field
//! in view).
//!
//! Fixed budgets: `hybrid` (the distance method the methods section measures fastest) at each
//! pyramid level (up to four triangles a pixel) and at every other chunk threshold step; the
//! best exact method is the fastest of those and `quadtree` (no distance stage). Auto runs twice: over the chunks (the default) and over
//! the pyramid's levels. Runs are long enough for auto to settle ([`FRAMES`]) and interleaved
//! by round; medians over rounds.

use std::sync::Arc;

use anyhow::{Context, Result};
use hc_cast::{BoundKind, Method};
use hc_field::Pack;
use hc_pipeline::{CameraPath, median};
use serde::Serialize;

use super::prep::PackInfo;
use super::rig::{Dist, Job, Rig, Views};
use super::{Plan, Progress};
use std::fmt::Write as _;

use crate::Results;
use crate::report::{absent, f1, f2, table};
use crate::stop::Section;

/// Frames a run (auto settles within a few dozen; quick runs: [`QUICK_FRAMES`]).
const FRAMES: u32 = 72;
const QUICK_FRAMES: u32 = 24;

/// One configuration's figures on one path.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct AutoRow {
    /// `flyover` or `low`.
    pub path: String,
    /// What ran: "hybrid level 4", "hybrid chunks at 4 px", "quadtree", "auto (chunks)" ...
    pub config: String,
    /// `fixed`, `exact` (a method without a budget to choose), `auto` or `default`.
    pub role: &'static str,
    /// Pipelined frames a second (median over rounds).
    pub fps: f64,
    pub distance_ms: f64,
    pub cast_ms: f64,
    pub cells_per_ray: f64,
    /// For auto runs: where its frames went and how often it moved (the last round's).
    pub auto: Option<String>,
}

/// One path's verdicts.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct AutoVerdict {
    pub path: String,
    /// The best fixed budget and its fps.
    pub best_fixed: (String, f64),
    /// Auto over the chunks (the default) against it.
    pub auto_ratio: f64,
    /// Auto over the pyramid's levels against the best fixed pyramid level.
    pub auto_pyramid_ratio: f64,
    /// The best exact method pipelined, and the default against it.
    pub best_exact: (String, f64),
    pub default_ratio: f64,
}

/// The section's results.
#[derive(Serialize, Default)]
pub(crate) struct AutoSection {
    pub terrain: String,
    pub image: (u32, u32),
    pub frames: u32,
    pub source: String,
    pub rows: Vec<AutoRow>,
    pub verdicts: Vec<AutoVerdict>,
    pub skipped: Option<String>,
}

/// The generated terrain this section uses: the largest.
fn terrain_of(packs: &[PackInfo]) -> Option<&PackInfo> {
    packs
        .iter()
        .filter(|p| p.kind == "generated")
        .max_by_key(|p| p.samples())
}

/// The low pass over `pack`: just above its highest point (extent units), across the field
/// from the south-west, looking nearly level.
fn low_path(pack: &Pack, frames: u32) -> Result<CameraPath> {
    let f = pack.field();
    let (ex, ez) = f.extent_xz();
    let (lo, hi) = f.height_range();
    let y = f64::from(hi - lo) / ex.max(ez) + 0.004;
    let text = format!(
        "description = \"low pass just above the highest peak, looking at the horizon\"\n\
         units = \"extent\"\nframes = {frames}\nfov = 45\n\
         [[key]]\nt = 0\neye = [0.10, {y}, 0.90]\ntarget = [0.60, {t}, 0.40]\n\
         [[key]]\nt = 1\neye = [0.50, {y}, 0.70]\ntarget = [0.90, {t}, 0.20]\n\
         [[key]]\nt = 2\neye = [0.80, {y}, 0.40]\ntarget = [0.30, {t}, 0.10]\n",
        t = y - 0.02,
    );
    CameraPath::parse(&text).context("the low path")
}

/// Progress steps of this section.
pub(crate) fn steps(plan: &Plan) -> u64 {
    2 * u64::from(plan.rounds.min(2))
}

/// One configuration of the section: its name, role, method, volume, level and whether it
/// runs `--level auto`.
type Setup = (String, &'static str, Method, BoundKind, usize, bool);

/// The configurations compared: every pyramid level of at most four triangles a pixel, every
/// other chunk step, `quadtree`, auto over the pyramid's levels, and the default (hybrid over
/// the chunks, auto from the step nearest the size rule's budget).
fn configs_for(plan: &Plan, pack: &Pack, default_level: usize) -> Result<Vec<Setup>> {
    let pixels = u64::from(plan.image.0) * u64::from(plan.image.1);
    let cap = (4 * pixels).max(1 << 20);
    let levels: Vec<usize> = (1..=pack.pyramid().len())
        .filter(|&l| {
            pack.pyramid().level(l).is_some_and(|g| {
                2 * u64::from(g.width().max(2) - 1) * u64::from(g.depth().max(2) - 1) <= cap
            })
        })
        .collect();
    // Every other step from 1.4 px (the finest, 0.7 px, is a frame a second at 16384^2 here).
    let steps: Vec<usize> = (3..=hc_cast::CHUNK_STEPS).step_by(2).collect();
    let mut configs: Vec<Setup> = Vec::new();
    for &l in &levels {
        configs.push((
            format!("hybrid level {l}"),
            "fixed",
            Method::Hybrid,
            BoundKind::Pyramid,
            l,
            false,
        ));
    }
    for &s in &steps {
        let sel = hc_cast::BoundSel {
            kind: BoundKind::Chunks,
            level: s,
        };
        configs.push((
            format!("hybrid {sel}"),
            "fixed",
            Method::Hybrid,
            BoundKind::Chunks,
            s,
            false,
        ));
    }
    configs.push((
        "quadtree".into(),
        "exact",
        Method::Quadtree,
        BoundKind::Pyramid,
        default_level,
        false,
    ));
    configs.push((
        "auto over the pyramid's levels".into(),
        "auto",
        Method::Hybrid,
        BoundKind::Pyramid,
        default_level,
        true,
    ));
    // The default: hybrid, the chunks, auto from the step nearest the size rule's budget.
    let (w, h) = plan.image;
    let cam0 = super::accuracy::path_camera_at(plan, pack, default_level, w, h, 0)?;
    let start = hc_session::chunk_step_for(pack, &cam0, default_level);
    configs.push((
        "default (hybrid, chunks, auto)".into(),
        "default",
        Method::Hybrid,
        BoundKind::Chunks,
        start,
        true,
    ));
    Ok(configs)
}

/// Runs the section.
pub(crate) fn run(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    progress: &Progress,
) -> Result<AutoSection> {
    let Some(info) = terrain_of(packs) else {
        return Ok(AutoSection {
            skipped: Some("no generated terrain".into()),
            ..AutoSection::default()
        });
    };
    let pack = Pack::open(&info.path)?;
    let frames = if plan.quick { QUICK_FRAMES } else { FRAMES };
    let flyover = CameraPath {
        frames,
        ..plan.path.clone()
    };
    let low = low_path(&pack, frames)?;
    let mut rig = Rig::new(plan, &pack, gpu)?;
    let dist = if gpu.is_some() { Dist::GPU } else { Dist::Cpu };
    let configs = configs_for(plan, &pack, rig.default_level())?;
    let rounds = plan.rounds.min(2);
    let paths = [("flyover", &flyover), ("low", &low)];
    // got[path][config] = per round (fps, distance, cast, cells), and the auto summary.
    let mut got: Vec<Vec<Vec<[f64; 4]>>> = vec![vec![Vec::new(); configs.len()]; paths.len()];
    let mut summaries: Vec<Vec<Option<String>>> = vec![vec![None; configs.len()]; paths.len()];
    let mut source = String::new();
    for round in 0..rounds {
        for (p, (name, path)) in paths.iter().enumerate() {
            progress.step(format!(
                "auto: {} configurations along the {name} path (round {}/{rounds})",
                configs.len() + 2,
                round + 1
            ));
            for (i, (label, _, method, bound, level, auto)) in configs.iter().enumerate() {
                let job = Job {
                    dist,
                    bound: *bound,
                    pipelined: true,
                    frames,
                    auto: *auto,
                    ..Job::new(plan, *method, *level, Views::Path(path))
                };
                let out = rig
                    .run(&job)
                    .with_context(|| format!("auto: {label} along the {name} path"))?;
                source = out.source.to_string();
                got[p][i].push([out.fps, out.distance_ms, out.cast_ms, out.cells_per_ray]);
                if *auto {
                    summaries[p][i] = rig.auto_summary();
                }
            }
            progress.done();
        }
    }
    let mut rows = Vec::new();
    let mut verdicts = Vec::new();
    for (p, (name, _)) in paths.iter().enumerate() {
        let col = |i: usize, c: usize| median(&got[p][i].iter().map(|r| r[c]).collect::<Vec<_>>());
        let mut at = |i: usize| {
            let (label, role, ..) = &configs[i];
            rows.push(AutoRow {
                path: (*name).into(),
                config: label.clone(),
                role,
                fps: col(i, 0),
                distance_ms: col(i, 1),
                cast_ms: col(i, 2),
                cells_per_ray: col(i, 3),
                auto: summaries[p][i].clone(),
            });
        };
        (0..configs.len()).for_each(&mut at);
        let fps = |i: usize| col(i, 0);
        let best_of = |pick: &dyn Fn(usize) -> bool| {
            (0..configs.len())
                .filter(|&i| pick(i))
                .max_by(|&a, &b| fps(a).total_cmp(&fps(b)))
        };
        let fixed = best_of(&|i| configs[i].1 == "fixed");
        let fixed_pyramid =
            best_of(&|i| configs[i].1 == "fixed" && configs[i].3 == BoundKind::Pyramid);
        let exact = best_of(&|i| matches!(configs[i].1, "fixed" | "exact"));
        let find = |role: &str| (0..configs.len()).find(|&i| configs[i].1 == role);
        let (Some(fixed), Some(fixed_pyramid), Some(exact), Some(auto_p), Some(default)) =
            (fixed, fixed_pyramid, exact, find("auto"), find("default"))
        else {
            continue;
        };
        verdicts.push(AutoVerdict {
            path: (*name).into(),
            best_fixed: (configs[fixed].0.clone(), fps(fixed)),
            auto_ratio: fps(default) / fps(fixed).max(1e-9),
            auto_pyramid_ratio: fps(auto_p) / fps(fixed_pyramid).max(1e-9),
            best_exact: (configs[exact].0.clone(), fps(exact)),
            default_ratio: fps(default) / fps(exact).max(1e-9),
        });
    }
    Ok(AutoSection {
        terrain: info.name.clone(),
        image: plan.image,
        frames,
        source,
        rows,
        verdicts,
        skipped: None,
    })
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(r: &Results) -> String {
    let mut o = String::new();
    o += "## `--level auto` and the default configuration (issue 15)\n\n";
    let no_auto = AutoSection::default();
    let auto = r.auto.as_ref().unwrap_or(&no_auto);
    match &auto.skipped {
        _ if r.auto.is_none() => absent(&mut o, r, Section::Auto),
        Some(why) => {
            let _ = writeln!(o, "Not run: {why}.\n");
        }
        None => {
            let _ = writeln!(
                o,
                "{}, {}x{}, {} frames a run, pipelined, on the `{}` source; medians over interleaved rounds. Fixed budgets are `hybrid` at each pyramid level and at every other chunk threshold step; the default is `hybrid` over the view-dependent chunks with `--level auto`; the best exact method is the fastest fixed budget or `quadtree` (no distance stage).\n",
                auto.terrain, auto.image.0, auto.image.1, auto.frames, auto.source
            );
            table(
                &mut o,
                &[
                    "path",
                    "best fixed",
                    "fps",
                    "auto / best fixed",
                    "auto over levels / best level",
                    "best exact",
                    "fps",
                    "default / best exact",
                ],
                auto.verdicts.iter().map(|v| {
                    vec![
                        v.path.clone(),
                        v.best_fixed.0.clone(),
                        f2(v.best_fixed.1),
                        f2(v.auto_ratio),
                        f2(v.auto_pyramid_ratio),
                        v.best_exact.0.clone(),
                        f2(v.best_exact.1),
                        f2(v.default_ratio),
                    ]
                }),
            );
            table(
                &mut o,
                &[
                    "path",
                    "configuration",
                    "fps",
                    "distance ms",
                    "cast ms",
                    "cells/ray",
                    "auto's frames",
                ],
                auto.rows.iter().map(|a| {
                    vec![
                        a.path.clone(),
                        a.config.clone(),
                        f2(a.fps),
                        f1(a.distance_ms),
                        f1(a.cast_ms),
                        f1(a.cells_per_ray),
                        a.auto.clone().unwrap_or_default(),
                    ]
                }),
            );
        }
    }
    o
}
