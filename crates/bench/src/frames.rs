//! Section "frames" (issue 30): whole frames by distance source, what a user sees — pipelined,
//! the distance stage included, `--level auto` settling the budget — on every generated
//! terrain the method sections render, along the benchmark's path:
//!
//! - `default`: `render`/`view` with no flags (`hybrid`, `--distance auto`: on a real device
//!   the GPU module with the `tiles` source measured beside it, else the `tiles` source);
//! - `tiles`: the `tiles` source alone (starts rasterized in the cast jobs), levels auto;
//! - `vulkan`: the GPU module alone over the view-dependent chunks, levels auto (on a CPU
//!   implementation of Vulkan such as lavapipe it shares the casters' cores);
//! - `quadtree`: the exact method without a distance stage;
//! - `oracle`: the exact start (its cast is the floor the other casts are compared with:
//!   "cast / oracle").
//!
//! Runs interleaved round by round; medians over rounds of each run's steady medians.

use std::sync::Arc;

use anyhow::{Context, Result};
use hc_cast::{BoundKind, Method};
use hc_field::Pack;
use hc_pipeline::{CameraPath, median};
use serde::Serialize;

use super::prep::PackInfo;
use super::report::{f1, f2, table};
use super::rig::{Dist, Job, Rig, Views};
use super::{Plan, Progress};

use crate::Results;
use crate::report::absent;
use crate::stop::Section;

/// Frames a run: enough for `--level auto` (and the choice of source) to settle.
const FRAMES: u32 = 40;
const QUICK_FRAMES: u32 = 12;

/// One configuration on one terrain.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct FrameRow {
    pub terrain: String,
    /// `default`, `tiles`, `vulkan`, `quadtree` or `oracle`.
    pub config: &'static str,
    /// The frames each source served ("tiles x38, vulkan x2").
    pub sources: String,
    /// Where `--level auto` was at the end (the last round's), or the fixed level.
    pub level: String,
    /// Pipelined frames a second.
    pub fps: f64,
    pub distance_ms: f64,
    pub cast_ms: f64,
    /// Of the cast, the `tiles` source's rasterization (CPU ms over the tiles).
    pub tile_starts_ms: f64,
    /// The cast against `oracle`'s on the same terrain.
    pub cast_vs_oracle: f64,
}

/// The section's results.
#[derive(Serialize, Default)]
pub(crate) struct FramesSection {
    pub image: (u32, u32),
    pub frames: u32,
    pub threads: usize,
    pub rows: Vec<FrameRow>,
}

/// Progress steps of this section.
pub(crate) fn steps(plan: &Plan, terrains: usize) -> u64 {
    terrains as u64 * u64::from(plan.rounds.min(2))
}

/// Runs the section over the generated terrains among `packs`.
pub(crate) fn run(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    progress: &Progress,
) -> Result<FramesSection> {
    let frames = if plan.quick { QUICK_FRAMES } else { FRAMES };
    let path = CameraPath {
        frames,
        ..plan.path.clone()
    };
    let rounds = plan.rounds.min(2);
    let mut rows = Vec::new();
    for info in packs.iter().filter(|p| p.kind == "generated") {
        let pack = Pack::open(&info.path)?;
        let mut rig = Rig::new(plan, &pack, gpu)?;
        let level = rig.default_level();
        let (w, h) = plan.image;
        let cam0 = super::accuracy::path_camera_at(plan, &pack, level, w, h, 0)?;
        let step = hc_session::chunk_step_for(&pack, &cam0, level);
        // (config, method, distance, bound, level, auto)
        let mut configs = vec![
            (
                "default",
                Method::Hybrid,
                Dist::Auto,
                BoundKind::Chunks,
                step,
                true,
            ),
            (
                "tiles",
                Method::Hybrid,
                Dist::Tiles,
                BoundKind::Pyramid,
                level,
                true,
            ),
        ];
        if gpu.is_some() {
            configs.push((
                "vulkan",
                Method::Hybrid,
                Dist::GPU,
                BoundKind::Chunks,
                step,
                true,
            ));
        }
        configs.push((
            "quadtree",
            Method::Quadtree,
            Dist::Cpu,
            BoundKind::Pyramid,
            level,
            false,
        ));
        configs.push((
            "oracle",
            Method::Oracle,
            Dist::Cpu,
            BoundKind::Pyramid,
            level,
            false,
        ));
        // got[config] = per round (fps, distance, cast, tile starts), with the last round's
        // sources and level.
        let mut got: Vec<Vec<[f64; 4]>> = vec![Vec::new(); configs.len()];
        let mut last: Vec<(String, String)> = vec![Default::default(); configs.len()];
        for round in 0..rounds {
            progress.step(format!(
                "frames: {} configurations on {} (round {}/{rounds})",
                configs.len(),
                info.name,
                round + 1
            ));
            for (i, &(name, method, dist, bound, level, auto)) in configs.iter().enumerate() {
                let job = Job {
                    dist,
                    bound,
                    pipelined: true,
                    frames,
                    auto,
                    ..Job::new(plan, method, level, Views::Path(&path))
                };
                let out = rig
                    .run(&job)
                    .with_context(|| format!("frames: {name} on {}", info.name))?;
                got[i].push([out.fps, out.distance_ms, out.cast_ms, out.tile_starts_ms]);
                let at = match auto {
                    true => rig.auto_summary().unwrap_or_default(),
                    false => format!("level {level}"),
                };
                last[i] = (sources_line(&out.sources), at);
            }
            progress.done();
        }
        let col = |i: usize, c: usize| median(&got[i].iter().map(|r| r[c]).collect::<Vec<_>>());
        let oracle = col(configs.len() - 1, 2);
        for (i, &(config, ..)) in configs.iter().enumerate() {
            rows.push(FrameRow {
                terrain: info.name.clone(),
                config,
                sources: last[i].0.clone(),
                level: last[i].1.clone(),
                fps: col(i, 0),
                distance_ms: col(i, 1),
                cast_ms: col(i, 2),
                tile_starts_ms: col(i, 3),
                cast_vs_oracle: col(i, 2) / oracle.max(1e-9),
            });
        }
    }
    Ok(FramesSection {
        image: plan.image,
        frames,
        threads: plan.threads,
        rows,
    })
}

impl FramesSection {
    /// The section's part of `report.md`.
    pub(crate) fn markdown(&self, o: &mut String) {
        use std::fmt::Write as _;
        let _ = writeln!(
            o,
            "{}x{}, {} frames a run along the path, pipelined (the distance stage included), {} casting threads, `hybrid` with `--level auto` unless named; medians over interleaved rounds. `default` is `--distance auto` (on a real device the GPU module, the `tiles` source measured beside it; else the `tiles` source); `tile starts` is the `tiles` source's rasterization inside the cast (CPU ms over the tiles); `cast / oracle` compares the cast with the exact start's.\n",
            self.image.0, self.image.1, self.frames, self.threads
        );
        table(
            o,
            &[
                "terrain",
                "configuration",
                "fps",
                "distance ms",
                "cast ms",
                "tile starts ms",
                "cast / oracle",
                "sources",
                "level",
            ],
            self.rows.iter().map(|r| {
                vec![
                    r.terrain.clone(),
                    r.config.into(),
                    f2(r.fps),
                    f1(r.distance_ms),
                    f1(r.cast_ms),
                    f1(r.tile_starts_ms),
                    f2(r.cast_vs_oracle),
                    r.sources.clone(),
                    r.level.clone(),
                ]
            }),
        );
    }
}

/// The frames each distance source served, as `tiles x8, vulkan x2`.
pub(super) fn sources_line(counts: &std::collections::BTreeMap<&'static str, u64>) -> String {
    let parts: Vec<String> = counts.iter().map(|(s, n)| format!("{s} x{n}")).collect();
    parts.join(", ")
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(r: &Results) -> String {
    let mut o = String::new();
    o += "## Whole frames by distance source (issue 30)\n\n";
    match &r.frames {
        None => absent(&mut o, r, Section::Frames),
        Some(f) => f.markdown(&mut o),
    }
    o
}
