//! Section 2, the method comparison (paper Figure 12): every traversal method on every
//! terrain along the camera path, casting time from a sequential run (stages do not overlap,
//! so the casters have the cores to themselves) and frames per second from a pipelined run,
//! the methods interleaved round by round so that drift on a noisy machine hits them alike.

use std::sync::Arc;

use anyhow::{Context, Result};
use hc_cast::Method;
use hc_field::Pack;
use serde::Serialize;

use super::prep::PackInfo;
use super::rig::{Job, Rig, Views};
use super::{Plan, Progress, Target};
use hc_pipeline::median;

use crate::Results;
use crate::report::{absent, f1, f2, table};
use crate::stop::Section;

/// The methods compared, in the order they run within a round.
pub(crate) const METHODS: [Method; 6] = [
    Method::Naive,
    Method::Coherence,
    Method::Quadtree,
    Method::Raster,
    Method::Hybrid,
    Method::Oracle,
];

/// One method on one terrain: medians over the rounds.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct MethodRow {
    pub terrain: String,
    pub kind: &'static str,
    pub width: u32,
    pub depth: u32,
    pub method: &'static str,
    pub level: usize,
    /// Distance source of the runs (`vulkan`, `cpu`, `exact` or `none`).
    pub source: &'static str,
    /// Median casting time per frame, sequential run (normals and sky).
    pub cast_ms: f64,
    /// The same, distances only (`--effects none`: no colour work), the work other casters
    /// time.
    pub distance_only_ms: f64,
    /// 1000 / cast_ms.
    pub cast_fps: f64,
    /// Median distance-stage time per frame, sequential run.
    pub distance_ms: f64,
    /// Frames per second of the pipelined run (all stages overlapped).
    pub pipelined_fps: f64,
    /// Cells visited per ray in the last frame.
    pub cells_per_ray: f64,
    /// Fraction of the last frame's pixels that hit the terrain (the path is meant to keep
    /// it near 90%).
    pub terrain_fraction: f64,
    /// Each round's casting time, in round order.
    pub rounds_cast_ms: Vec<f64>,
}

/// One round of one method: cast ms, distance ms, pipelined fps, cells/ray, source, terrain
/// fraction, distance-only cast ms.
type Round = (f64, f64, f64, f64, &'static str, f64, f64);

/// Progress steps of this section.
pub(crate) fn steps(plan: &Plan, terrains: usize) -> u64 {
    (terrains * METHODS.len()) as u64 * u64::from(plan.rounds)
}

/// Runs the comparison on every pack.
pub(crate) fn run(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    progress: &Progress,
) -> Result<Vec<MethodRow>> {
    let mut rows = Vec::new();
    for info in packs {
        let pack = Pack::open(&info.path)?;
        let mut rig = Rig::new(plan, &pack, gpu)?;
        let level = rig.default_level();
        let mut got: Vec<Vec<Round>> = vec![Vec::new(); METHODS.len()];
        for round in 0..plan.rounds {
            for (k, &method) in METHODS.iter().enumerate() {
                progress.step(format!(
                    "methods: {} {} (round {}/{})",
                    info.name,
                    method.name(),
                    round + 1,
                    plan.rounds
                ));
                let job = Job::new(plan, method, level, Views::Path(&plan.path));
                let seq = rig
                    .run(&job)
                    .with_context(|| format!("{} on {}", method.name(), info.name))?;
                let pipe = rig
                    .run(&Job {
                        pipelined: true,
                        ..job.clone()
                    })
                    .with_context(|| format!("{} on {} (pipelined)", method.name(), info.name))?;
                let bare = rig
                    .run(&Job {
                        effects: hc_cast::Effects::NONE,
                        ..job
                    })
                    .with_context(|| {
                        format!("{} on {} (distances only)", method.name(), info.name)
                    })?;
                got[k].push((
                    seq.cast_ms,
                    seq.distance_ms,
                    pipe.fps,
                    seq.cells_per_ray,
                    seq.source,
                    seq.hits as f64 / f64::from(plan.image.0 * plan.image.1),
                    bare.cast_ms,
                ));
                progress.done();
            }
        }
        for (k, &method) in METHODS.iter().enumerate() {
            let r = &got[k];
            let col = |f: fn(&Round) -> f64| median(&r.iter().map(f).collect::<Vec<_>>());
            let cast_ms = col(|x| x.0);
            rows.push(MethodRow {
                terrain: info.name.clone(),
                kind: info.kind,
                width: info.width,
                depth: info.depth,
                method: method.name(),
                level,
                source: r.first().map_or("none", |x| x.4),
                cast_ms,
                cast_fps: 1e3 / cast_ms.max(1e-9),
                distance_only_ms: col(|x| x.6),
                distance_ms: col(|x| x.1),
                pipelined_fps: col(|x| x.2),
                cells_per_ray: col(|x| x.3),
                terrain_fraction: col(|x| x.5),
                rounds_cast_ms: r.iter().map(|x| x.0).collect(),
            });
        }
    }
    Ok(rows)
}

/// Issue 6's targets, judged on the largest generated terrain of the run (they are stated for
/// 16384^2, 800x600, 2 threads: a run under other conditions says so instead of judging).
pub(crate) fn targets(plan: &Plan, rows: &[MethodRow]) -> Vec<Target> {
    let Some(&side) = plan.sizes.iter().max() else {
        return Vec::new();
    };
    let at = |m: &str| {
        rows.iter()
            .find(|r| r.kind == "generated" && r.width == side && r.method == m)
    };
    let (Some(raster), Some(hybrid), Some(naive), Some(quadtree), Some(oracle)) = (
        at("raster"),
        at("hybrid"),
        at("naive"),
        at("quadtree"),
        at("oracle"),
    ) else {
        return Vec::new();
    };
    let best = if raster.cast_ms <= hybrid.cast_ms {
        raster
    } else {
        hybrid
    };
    let conditions = side == 16384 && plan.image == (800, 600) && plan.threads == 2;
    let judge = |ok: bool| conditions.then_some(ok);
    let cond_note = if conditions {
        String::new()
    } else {
        format!(
            " (this run: {side}^2, {}x{}, {} threads; the targets are stated for 16384^2, 800x600, 2 threads)",
            plan.image.0, plan.image.1, plan.threads
        )
    };
    let floor_fps = 1e3 / oracle.cast_ms.max(1e-9);
    vec![
        Target {
            what: format!("best of raster/hybrid casting fps{cond_note}"),
            goal: ">= 30 fps".into(),
            measured: format!(
                "{} {:.1} fps ({:.1} ms); the oracle floor (shading and one intersection a pixel, no traversal) is {floor_fps:.1} fps here",
                best.method, best.cast_fps, best.cast_ms
            ),
            met: judge(best.cast_fps >= 30.0),
        },
        Target {
            what: "speed-up over naive".into(),
            goal: ">= 10x".into(),
            measured: format!(
                "{} {:.1}x",
                best.method,
                naive.cast_ms / best.cast_ms.max(1e-9)
            ),
            met: judge(naive.cast_ms >= 10.0 * best.cast_ms),
        },
        Target {
            what: "speed-up over quadtree".into(),
            goal: ">= 2x".into(),
            measured: format!(
                "{} {:.2}x",
                best.method,
                quadtree.cast_ms / best.cast_ms.max(1e-9)
            ),
            met: judge(quadtree.cast_ms >= 2.0 * best.cast_ms),
        },
        Target {
            what: "distance to the oracle floor".into(),
            goal: "within 1.5x".into(),
            measured: format!(
                "{} {:.2}x oracle ({:.1} ms vs {:.1} ms)",
                best.method,
                best.cast_ms / oracle.cast_ms.max(1e-9),
                best.cast_ms,
                oracle.cast_ms
            ),
            met: judge(best.cast_ms <= 1.5 * oracle.cast_ms),
        },
    ]
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(r: &Results) -> String {
    let mut o = String::new();
    o += "## Methods (paper Figure 12)\n\n";
    let methods = r.methods.as_deref().unwrap_or_default();
    if r.methods.is_some() {
        o += "![casting](methods_cast.png)\n\n![pipelined](methods_pipelined.png)\n\n";
    } else {
        absent(&mut o, r, Section::Methods);
    }
    table(
        &mut o,
        &[
            "terrain",
            "method",
            "level",
            "source",
            "cast ms",
            "cast fps",
            "distances only, cast ms",
            "distance ms",
            "pipelined fps",
            "cells/ray",
            "terrain",
        ],
        methods.iter().map(|m| {
            vec![
                format!("{} ({}x{})", m.terrain, m.width, m.depth),
                m.method.into(),
                m.level.to_string(),
                m.source.into(),
                f1(m.cast_ms),
                f2(m.cast_fps),
                f1(m.distance_only_ms),
                f1(m.distance_ms),
                f2(m.pipelined_fps),
                f1(m.cells_per_ray),
                format!("{:.0}%", 100.0 * m.terrain_fraction),
            ]
        }),
    );
    o
}
