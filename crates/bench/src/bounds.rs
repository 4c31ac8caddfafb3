//! Section "bounds" (issue 15): a regular pyramid level against a conservative TIN and against
//! view-dependent chunks of the same triangle budget (the chunks' threshold step whose frames
//! draw, on average along the path, nearest the level's triangles), on a generated terrain
//! along the benchmark path: the mean gap between where
//! rays start and where they hit, cells walked per ray, cast and distance-stage milliseconds
//! (sequential) and end-to-end frames per second (pipelined), with the device this machine has
//! (lavapipe here), and what building each TIN cost.

use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use hc_cast::{
    AnyField, BoundKind, BoundSel, Bounds, DistanceBuffer, GridRay, INSIDE, Method, RayStats,
    SurfaceKind, fill_cpu, quadtree, with_field,
};
use hc_field::Pack;
use serde::Serialize;

use super::prep::PackInfo;
use super::rig::{Dist, Job, Rig, Views};
use super::{Plan, Progress};
use hc_pipeline::median;
use std::fmt::Write as _;

use crate::Results;
use crate::report::{absent, f1, f2, table};
use crate::stop::Section;

/// Fields larger than this a side are not used (a TIN of one costs minutes to build).
const MAX_SIDE: u32 = 4097;
/// Budgets (a level's triangles) compared: from this many ...
const MIN_TRIANGLES: u64 = 2_000;
/// ... to this many (a quick run: [`QUICK_MAX_TRIANGLES`]).
const MAX_TRIANGLES: u64 = 600_000;
const QUICK_MAX_TRIANGLES: u64 = 140_000;
/// The gap is measured on this many frames of the path at this size (the `cpu` source's
/// starts, the exact hits of `quadtree`).
const GAP_FRAMES: u32 = 4;
const GAP_SIZE: (u32, u32) = (200, 150);
/// The chunks' triangles a frame are averaged over this many frames of the path (at the
/// benchmark's image size, which the chunks' projected threshold depends on).
const CHUNK_FRAMES: u32 = 8;
/// The volumes compared at each budget.
const KINDS: usize = 3;

/// One bounding volume's figures.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct BoundRow {
    /// `pyramid`, `tin` or `chunks`.
    pub kind: &'static str,
    /// The level, the TIN's number, or the chunks' threshold step.
    pub level: usize,
    /// The pyramid level whose triangle count the row matches.
    pub budget_level: usize,
    /// The mesh's triangles (with its skirts and floor: what the device draws; for the
    /// chunks, the mean over the path's frames, walls included).
    pub triangles: usize,
    /// Mean of `t_hit - t_start` over the pixels that hit, in world units.
    pub mean_gap: f64,
    pub cells_per_ray: f64,
    pub cast_ms: f64,
    pub distance_ms: f64,
    /// Pipelined, end to end.
    pub fps: f64,
}

/// The section's results.
#[derive(Serialize, Default)]
pub(crate) struct BoundsSection {
    pub terrain: String,
    pub image: (u32, u32),
    /// The distance source the timed runs used (`vulkan` or `cpu`).
    pub source: String,
    pub rows: Vec<BoundRow>,
    /// Seconds to build each TIN (in the rows' order of TINs).
    pub tin_build_s: Vec<f64>,
    /// Why the section is empty, when it is.
    pub skipped: Option<String>,
}

/// The generated terrain this section uses: the largest one no larger than [`MAX_SIDE`].
fn terrain_of(packs: &[PackInfo]) -> Option<&PackInfo> {
    packs
        .iter()
        .filter(|p| p.kind == "generated" && p.width.max(p.depth) <= MAX_SIDE)
        .max_by_key(|p| p.samples())
}

/// The levels of a `w x d` field's pyramid compared, with their surface's triangles.
fn levels_for(plan: &Plan, w: u32, d: u32) -> Vec<(usize, u64)> {
    let max = if plan.quick {
        QUICK_MAX_TRIANGLES
    } else {
        MAX_TRIANGLES
    };
    hc_field::pyramid_sizes(w, d)
        .iter()
        .enumerate()
        .map(|(i, &(lw, ld))| {
            (
                i + 1,
                2 * u64::from(lw.max(2) - 1) * u64::from(ld.max(2) - 1),
            )
        })
        .filter(|(_, t)| (MIN_TRIANGLES..=max).contains(t))
        .collect()
}

/// Progress steps of this section.
pub(crate) fn steps(plan: &Plan) -> u64 {
    let side = plan
        .sizes
        .iter()
        .copied()
        .filter(|&s| s <= MAX_SIDE)
        .max()
        .unwrap_or(0);
    let n = levels_for(plan, side, side).len() as u64;
    if n == 0 {
        return 0;
    }
    // Building the TINs, the gap, and each level's volumes a round.
    2 + n * u64::from(plan.rounds.min(2))
}

/// Runs the section.
pub(crate) fn run(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    progress: &Progress,
) -> Result<BoundsSection> {
    let Some(info) = terrain_of(packs) else {
        return Ok(BoundsSection {
            skipped: Some(format!("no generated terrain of at most {MAX_SIDE} a side")),
            ..BoundsSection::default()
        });
    };
    let levels = levels_for(plan, info.width, info.depth);
    if levels.is_empty() {
        return Ok(BoundsSection {
            skipped: Some(format!(
                "{}: no level of {MIN_TRIANGLES}..{MAX_TRIANGLES} triangles",
                info.name
            )),
            ..BoundsSection::default()
        });
    }
    progress.step(format!("bounds: {} TINs over {}", levels.len(), info.name));
    let pack = Pack::open(&info.path)?;
    let path = info.path.with_extension("tins.hcf");
    let mut tin_build_s = Vec::new();
    let tins: Vec<hc_field::Tin> = levels
        .iter()
        .map(|&(_, t)| {
            let start = Instant::now();
            let tin = hc_prep::build_tin(pack.field(), hc_prep::TinLimit::Triangles(t as usize));
            tin_build_s.push(start.elapsed().as_secs_f64());
            tin
        })
        .collect();
    let contents = hc_field::PackContents {
        field: pack.field(),
        pyramid: pack.pyramid(),
        mipmap: pack.mipmap(),
        texture: None,
        shadows: None,
        normals: None,
        tins: &tins,
        source: format!("{} with {} TINs", info.name, tins.len()),
    };
    hc_field::write_pack(&path, &contents)?;
    progress.done();
    let result = (|| {
        let tpack = Pack::open(&path)?;
        measure(plan, &tpack, gpu, &levels, progress).map(|(rows, source)| BoundsSection {
            terrain: info.name.clone(),
            image: plan.image,
            source,
            rows,
            tin_build_s: tin_build_s.clone(),
            skipped: None,
        })
    })();
    let _ = std::fs::remove_file(&path);
    result
}

/// The rows for `levels` (the pyramid's, then the TIN of each budget: the pack's TINs are
/// numbered finest first, as `levels` goes).
fn measure(
    plan: &Plan,
    pack: &Pack,
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    levels: &[(usize, u64)],
    progress: &Progress,
) -> Result<(Vec<BoundRow>, String)> {
    let steps = chunk_triangles(plan, pack)?;
    let sels: Vec<(BoundSel, usize)> = levels
        .iter()
        .enumerate()
        .flat_map(|(k, &(l, t))| {
            // The step whose mean triangle count is nearest the level's (by ratio).
            let step = steps
                .iter()
                .min_by(|a, b| {
                    let off = |x: f64| (x.max(1.0) / (t as f64)).ln().abs();
                    off(a.1).total_cmp(&off(b.1))
                })
                .map_or(1, |s| s.0);
            [
                (BoundKind::Pyramid, l),
                (BoundKind::Tin, k + 1),
                (BoundKind::Chunks, step),
            ]
            .map(|(kind, level)| (BoundSel { kind, level }, l))
        })
        .collect();
    progress.step("bounds: gaps between starts and hits".to_string());
    let gaps = mean_gaps(plan, pack, &sels)?;
    progress.done();
    let mut rig = Rig::new(plan, pack, gpu)?;
    let dist = if gpu.is_some() { Dist::GPU } else { Dist::Cpu };
    let rounds = plan.rounds.min(2);
    // Per volume, per round: distance, cast, cells (sequential), fps (pipelined).
    let mut got: Vec<Vec<[f64; 4]>> = vec![Vec::new(); sels.len()];
    let mut source = String::new();
    for round in 0..rounds {
        for (k, &(l, _)) in levels.iter().enumerate() {
            progress.step(format!(
                "bounds: level {l}, its TIN and its chunks (round {}/{rounds})",
                round + 1
            ));
            for i in KINDS * k..KINDS * (k + 1) {
                let (sel, _) = sels[i];
                let job = |pipelined| Job {
                    dist,
                    bound: sel.kind,
                    pipelined,
                    ..Job::new(plan, Method::Raster, sel.level, Views::Path(&plan.path))
                };
                let seq = rig
                    .run(&job(false))
                    .with_context(|| format!("bounds: {sel}"))?;
                let pipe = rig
                    .run(&job(true))
                    .with_context(|| format!("bounds: {sel}, pipelined"))?;
                source = seq.source.to_string();
                got[i].push([seq.distance_ms, seq.cast_ms, seq.cells_per_ray, pipe.fps]);
            }
            progress.done();
        }
    }
    let mut rows = Vec::new();
    for (i, &(sel, budget_level)) in sels.iter().enumerate() {
        let col = |c: usize| median(&got[i].iter().map(|r| r[c]).collect::<Vec<_>>());
        let chunks = || {
            steps
                .iter()
                .find(|s| s.0 == sel.level)
                .map_or(0, |s| s.1.round() as usize)
        };
        let triangles = match sel.kind {
            BoundKind::Chunks => chunks(),
            _ => rig.mesh_size(sel).map_or_else(
                || match sel.kind {
                    BoundKind::Pyramid => levels
                        .iter()
                        .find(|l| l.0 == sel.level)
                        .map_or(0, |l| l.1 as usize),
                    BoundKind::Tin => pack.tins().get(sel.level - 1).map_or(0, hc_field::Tin::len),
                    BoundKind::Chunks => chunks(),
                },
                |m| m.0,
            ),
        };
        rows.push(BoundRow {
            kind: sel.kind.name(),
            level: sel.level,
            budget_level,
            triangles,
            mean_gap: gaps[i],
            cells_per_ray: col(2),
            cast_ms: col(1),
            distance_ms: col(0),
            fps: col(3),
        });
    }
    Ok((rows, source))
}

/// Each chunk threshold step with the mean triangles its frames draw (tops, walls; what the
/// GPU module's index list holds) over [`CHUNK_FRAMES`] frames of the path at the
/// benchmark's image size.
fn chunk_triangles(plan: &Plan, pack: &Pack) -> Result<Vec<(usize, f64)>> {
    let field = pack.field();
    let (h_min, _) = field.height_range();
    let Some(grid) = hc_cast::ChunkGrid::new(pack.pyramid(), field.cell() as f32, h_min) else {
        return Ok(Vec::new());
    };
    let mesh = hc_gpu::ChunkMesh::new(&grid);
    let mut chunks = hc_cast::BoundChunks::new(grid);
    let (w, h) = plan.image;
    let cams = (0..CHUNK_FRAMES)
        .map(|f| {
            let k = (f * plan.frames.max(1)) / CHUNK_FRAMES;
            super::accuracy::path_camera_at(plan, pack, 1, w, h, k)
        })
        .collect::<Result<Vec<_>>>()?;
    let mut idx = Vec::new();
    Ok((1..=hc_cast::CHUNK_STEPS)
        .map(|step| {
            let total: usize = cams
                .iter()
                .map(|cam| {
                    chunks.replan(cam, step);
                    mesh.indices(&chunks, &mut idx);
                    idx.len() / 3
                })
                .sum();
            (step, total as f64 / cams.len().max(1) as f64)
        })
        .collect())
}

/// For each volume, the mean of `t_hit - t_start` over the pixels that hit, on
/// [`GAP_FRAMES`] frames of the path at [`GAP_SIZE`]: the `cpu` source's starts (the exact
/// entry into the volume, less its margin; the eye inside counts as 0), `quadtree`'s exact
/// hits from the eye.
fn mean_gaps(plan: &Plan, pack: &Pack, sels: &[(BoundSel, usize)]) -> Result<Vec<f64>> {
    let field = pack.field();
    let (h_min, _) = field.height_range();
    let mut bounds = Bounds::new(pack.pyramid(), pack.tins(), field.cell() as f32, h_min);
    let any = AnyField::new(field, pack.mipmap());
    let mut sums = vec![(0.0f64, 0u64); sels.len()];
    let (w, h) = GAP_SIZE;
    for f in 0..GAP_FRAMES {
        let k = (f * plan.frames.max(1)) / GAP_FRAMES;
        let cam = super::accuracy::path_camera_at(plan, pack, sels[0].0.level, w, h, k)?;
        // The chunks are planned for the benchmark's image size (their threshold is in its
        // pixels), whatever size the gap is measured at.
        let (iw, ih) = plan.image;
        let planned = super::accuracy::path_camera_at(plan, pack, sels[0].0.level, iw, ih, k)?;
        let hits: Vec<Option<f32>> = with_field!(&any, fld => {
            let mut st = RayStats::default();
            (0..h)
                .flat_map(|py| (0..w).map(move |px| (px, py)))
                .map(|(px, py)| {
                    let g = GridRay::new(&cam.ray(px, py), fld.cell);
                    quadtree::cast_quadtree(fld, SurfaceKind::Bilinear, &g, 0.0, &mut st).map(|hit| hit.t)
                })
                .collect()
        });
        for (i, &(sel, _)) in sels.iter().enumerate() {
            let b = bounds.get(sel, &planned)?;
            let mut dist = DistanceBuffer::new(w, h);
            fill_cpu(&mut dist, &cam, b);
            for (t, hit) in dist.t.iter().zip(&hits) {
                if let Some(th) = hit {
                    let ts = if *t == INSIDE { 0.0 } else { *t };
                    sums[i].0 += f64::from(th - ts.min(*th));
                    sums[i].1 += 1;
                }
            }
        }
    }
    Ok(sums
        .iter()
        .map(|&(s, n)| if n > 0 { s / n as f64 } else { 0.0 })
        .collect())
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(r: &Results) -> String {
    let mut o = String::new();
    o += "## Bounding volumes at equal triangle budgets (issue 15)\n\n";
    let no_bounds = BoundsSection::default();
    let bounds = r.bounds.as_ref().unwrap_or(&no_bounds);
    match &bounds.skipped {
        _ if r.bounds.is_none() => absent(&mut o, r, Section::Bounds),
        Some(why) => {
            let _ = writeln!(o, "Not run: {why}.\n");
        }
        None => {
            let build: Vec<String> = bounds
                .tin_build_s
                .iter()
                .map(|s| format!("{s:.1}"))
                .collect();
            let _ = writeln!(
                o,
                "{}, the benchmark path at {}x{}, `raster`: each pyramid level against a conservative TIN built to the same triangle budget (the level's surface) and against view-dependent chunks at the threshold step whose frames draw, on average along the path, nearest that many triangles (the triangles column counts the mesh the device draws, skirts, walls and floor included; for the chunks, the mean over 8 frames of the path). Mean gap: the mean of `t_hit - t_start` over the pixels that hit (the `cpu` source's starts, `quadtree`'s hits, 4 frames at 200x150). Cast and distance ms sequential, frames a second pipelined, on the `{}` source; medians over interleaved rounds. Building the TINs took {} s.\n",
                bounds.terrain,
                bounds.image.0,
                bounds.image.1,
                bounds.source,
                build.join(", ")
            );
            table(
                &mut o,
                &[
                    "volume",
                    "budget of level",
                    "triangles",
                    "mean gap",
                    "cells/ray",
                    "cast ms",
                    "distance ms",
                    "pipelined fps",
                ],
                bounds.rows.iter().map(|b| {
                    vec![
                        format!("{} {}", b.kind, b.level),
                        b.budget_level.to_string(),
                        b.triangles.to_string(),
                        f1(b.mean_gap),
                        f1(b.cells_per_ray),
                        f1(b.cast_ms),
                        f1(b.distance_ms),
                        f2(b.fps),
                    ]
                }),
            );
        }
    }
    o
}
