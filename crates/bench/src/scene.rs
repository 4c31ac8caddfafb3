//! Section 6, scenes with objects (issue 14): on the Puget Sound DEM, herds of Spot (the
//! bundled cow, 5,856 triangles a copy) scattered over the field, from a few copies to
//! millions of triangles, seen from `configs/puget_objects.toml`'s camera with its effects
//! (normals, sky, fog, traced shadows). Per herd, the variants of the issue: the BVH searched
//! from the proxies' start or from the camera, turned boxes or world boxes, by proxy budget;
//! and the terrain alone beside them. Each row: BVH nodes and triangle tests a primary ray,
//! shadow rays' nodes, cast and distance-stage ms (sequential), end-to-end frames a second
//! (pipelined). Variants run in interleaved rounds (A B C ... A B C ...), medians over them.

use std::sync::Arc;

use anyhow::{Context, Result};
use hc_cast::{Camera, Effect, Effects, Method, ObjectStart};
use hc_field::Pack;
use hc_pipeline::median;
use hc_scene::{ObjectSpec, ProxyKind, Scatter};
use serde::Serialize;

use super::prep::PackInfo;
use super::rig::{Job, Rig, Views};
use super::{Plan, Progress};
use std::fmt::Write as _;

use crate::Results;
use crate::report::{absent, f1, f2, table};
use crate::stop::Section;

/// The camera and lighting of `configs/puget_objects.toml` (eye, target, fov in degrees).
const EYE: [f64; 3] = [70000.0, 14000.0, 150000.0];
const TARGET: [f64; 3] = [80000.0, 1500.0, 112000.0];
const FOV: f64 = 45.0;

/// One variant of one herd.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct SceneRow {
    /// Copies of Spot (0: the terrain alone).
    pub copies: usize,
    pub triangles: usize,
    /// `oriented`, `boxes`, or `none` for the terrain alone.
    pub proxies: &'static str,
    pub budget: usize,
    /// Boxes the budget gave.
    pub boxes: usize,
    /// Where the BVH search starts: `t-start` or `camera`.
    pub from: &'static str,
    /// Loading, placing and building the BVH (once a herd), s.
    pub build_s: f64,
    /// Pixels whose nearest hit is an object.
    pub object_pixels: u64,
    /// BVH nodes visited a primary ray (the rays cast into the field, those that skip the
    /// BVH included; pixels whose ray misses the field's bound are not counted, though their
    /// BVH work is: `render`'s count).
    pub nodes_per_ray: f64,
    /// Triangle tests a primary ray.
    pub tests_per_ray: f64,
    /// Shadow rays' BVH nodes a primary ray.
    pub shadow_nodes_per_ray: f64,
    pub cast_ms: f64,
    pub distance_ms: f64,
    pub pipelined_fps: f64,
    /// The distance source that ran.
    pub source: &'static str,
}

/// The section's results.
#[derive(Serialize, Default)]
pub(crate) struct SceneSection {
    pub terrain: String,
    pub image: (u32, u32),
    pub level: usize,
    pub rows: Vec<SceneRow>,
    /// Why the section is empty, when it is.
    pub skipped: Option<String>,
}

/// A variant: proxies, budget, start.
type Variant = (ProxyKind, usize, ObjectStart);

const VARIANTS: [Variant; 5] = [
    (ProxyKind::Oriented, 2400, ObjectStart::TStart),
    (ProxyKind::Oriented, 2400, ObjectStart::Camera),
    (ProxyKind::Boxes, 2400, ObjectStart::TStart),
    (ProxyKind::Oriented, 240, ObjectStart::TStart),
    (ProxyKind::Oriented, 24000, ObjectStart::TStart),
];

/// The herds: copies of Spot (300 copies are 1.76M triangles).
fn herds(plan: &Plan) -> Vec<usize> {
    if plan.quick { vec![20] } else { vec![20, 300] }
}

/// Progress steps of this section.
pub(crate) fn steps(plan: &Plan) -> u64 {
    herds(plan).len() as u64 * (1 + u64::from(plan.rounds))
}

fn kind_name(k: ProxyKind) -> &'static str {
    match k {
        ProxyKind::Oriented => "oriented",
        ProxyKind::Boxes => "boxes",
    }
}

/// The effects every scene run renders: Puget Sound's (normals, sky, fog, traced shadows).
fn scene_effects() -> Result<Effects> {
    let list = [
        Effect::Normals,
        Effect::Sky,
        Effect::Fog,
        Effect::TracedShadows,
    ];
    Ok(Effects::from_list(&list, 800_000.0)?)
}

/// Runs the section.
pub(crate) fn run(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    progress: &Progress,
) -> Result<SceneSection> {
    let Some(info) = packs.iter().find(|p| p.name.starts_with("Puget")) else {
        return Ok(SceneSection {
            skipped: Some("the Puget Sound pack is missing".into()),
            ..SceneSection::default()
        });
    };
    let pack = Pack::open(&info.path)?;
    let spot = plan.data.join("meshes/spot_triangulated.obj");
    anyhow::ensure!(
        spot.is_file(),
        "{}: the bundled mesh is missing (--data names the directory holding it)",
        spot.display()
    );
    let (w, h) = plan.image;
    let cam = Camera::look_at(EYE.into(), TARGET.into(), FOV, w, h)
        .context("the scene section's camera")?;
    let effects = scene_effects()?;
    // A rig a herd (the scene and its BVH built once), and the terrain alone.
    let mut rigs = Vec::new();
    for copies in herds(plan) {
        progress.step(format!("scenes: placing {copies} copies of Spot, BVH"));
        let spec = ObjectSpec {
            model: "meshes/spot_triangulated.obj".into(),
            texture: Some("meshes/spot_texture.png".into()),
            scale: 2500.0,
            yaw: 0.0,
            position: None,
            scatter: Some(Scatter {
                count: copies as u32,
                seed: 7,
                min_gap: 500.0,
            }),
            lift: 1800.0,
        };
        let t0 = std::time::Instant::now();
        let rig = Rig::with_objects(plan, &pack, gpu, vec![spec], plan.data.clone())?;
        rigs.push((copies, rig, t0.elapsed().as_secs_f64()));
        progress.done();
    }
    let mut alone = Rig::new(plan, &pack, gpu)?;
    let level = alone.default_level();
    let job = Job {
        effects,
        ..Job::new(plan, Method::Raster, level, Views::Fixed(&cam))
    };
    let pipelined = Job {
        pipelined: true,
        ..job.clone()
    };
    // Per herd and variant (the terrain alone last), per round: the sequential and the
    // pipelined outcome.
    let mut got: Vec<Vec<Vec<[f64; 7]>>> = vec![vec![Vec::new(); VARIANTS.len()]; rigs.len()];
    let mut alone_got: Vec<[f64; 3]> = Vec::new();
    let mut alone_source = "";
    let mut last = vec![vec![(0u64, ""); VARIANTS.len()]; rigs.len()];
    let mut boxes = vec![vec![0usize; VARIANTS.len()]; rigs.len()];
    for round in 0..plan.rounds {
        for (r, (copies, rig, _)) in rigs.iter_mut().enumerate() {
            progress.step(format!(
                "scenes: {copies} copies, {} variants (round {}/{})",
                VARIANTS.len(),
                round + 1,
                plan.rounds
            ));
            for (v, &(kind, budget, from)) in VARIANTS.iter().enumerate() {
                rig.set_objects(kind, budget, from)?;
                boxes[r][v] = rig.proxy_count();
                let s = rig.run(&job).context("scenes: sequential run")?;
                let p = rig.run(&pipelined).context("scenes: pipelined run")?;
                let per_ray = |n: u64| n as f64 / s.rays.max(1) as f64;
                got[r][v].push([
                    per_ray(s.object_work.nodes),
                    per_ray(s.object_work.tests),
                    per_ray(s.object_shadow_work.nodes),
                    s.cast_ms,
                    s.distance_ms,
                    p.fps,
                    s.object_hits as f64,
                ]);
                last[r][v] = (s.object_hits, s.source);
            }
            let s = alone.run(&job).context("scenes: the terrain alone")?;
            let p = alone.run(&pipelined).context("scenes: the terrain alone")?;
            alone_got.push([s.cast_ms, s.distance_ms, p.fps]);
            alone_source = s.source;
            progress.done();
        }
    }
    let mut rows = Vec::new();
    let col = |runs: &[[f64; 7]], i: usize| median(&runs.iter().map(|r| r[i]).collect::<Vec<_>>());
    let alone_col = |i: usize| median(&alone_got.iter().map(|r| r[i]).collect::<Vec<_>>());
    rows.push(SceneRow {
        copies: 0,
        triangles: 0,
        proxies: "none",
        budget: 0,
        boxes: 0,
        from: "-",
        build_s: 0.0,
        object_pixels: 0,
        nodes_per_ray: 0.0,
        tests_per_ray: 0.0,
        shadow_nodes_per_ray: 0.0,
        cast_ms: alone_col(0),
        distance_ms: alone_col(1),
        pipelined_fps: alone_col(2),
        source: alone_source,
    });
    for (r, (copies, rig, build_s)) in rigs.iter().enumerate() {
        for (v, &(kind, budget, from)) in VARIANTS.iter().enumerate() {
            let runs = &got[r][v];
            rows.push(SceneRow {
                copies: *copies,
                triangles: rig.object_size().1,
                proxies: kind_name(kind),
                budget,
                boxes: boxes[r][v],
                from: from.name(),
                build_s: *build_s,
                object_pixels: last[r][v].0,
                nodes_per_ray: col(runs, 0),
                tests_per_ray: col(runs, 1),
                shadow_nodes_per_ray: col(runs, 2),
                cast_ms: col(runs, 3),
                distance_ms: col(runs, 4),
                pipelined_fps: col(runs, 5),
                source: last[r][v].1,
            });
        }
    }
    Ok(SceneSection {
        terrain: info.name.clone(),
        image: plan.image,
        level,
        rows,
        skipped: None,
    })
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(r: &Results) -> String {
    let mut o = String::new();
    o += "## Scenes with objects (issue 14)\n\n";
    let no_scenes = SceneSection::default();
    let scenes = r.scenes.as_ref().unwrap_or(&no_scenes);
    match &scenes.skipped {
        _ if r.scenes.is_none() => absent(&mut o, r, Section::Scenes),
        Some(why) => {
            let _ = writeln!(o, "Not run: {why}.\n");
        }
        None => {
            let _ = writeln!(
                o,
                "Herds of Spot (5,856 triangles a copy, scale 2500) scattered over {}, seen from `configs/puget_objects.toml`'s camera at {}x{} with normals, sky, fog and traced shadows, `raster` at level {}. Per ray (a primary ray cast into the field, as `render` counts them: the sky pixels whose ray misses the field's bound are not counted, though their BVH work is; those that meet no proxy and skip the BVH are): BVH nodes and triangle tests of the primary rays and the shadow rays' nodes; cast and distance-stage ms sequential, frames a second pipelined; medians over interleaved rounds. `from`: where the BVH search starts (`t-start`: the proxies' start in the distance buffer; `camera`: the eye).\n",
                scenes.terrain, scenes.image.0, scenes.image.1, scenes.level
            );
            table(
                &mut o,
                &[
                    "copies",
                    "triangles",
                    "proxies",
                    "budget (boxes)",
                    "from",
                    "object px",
                    "nodes/ray",
                    "tests/ray",
                    "shadow nodes/ray",
                    "cast ms",
                    "distance ms",
                    "pipelined fps",
                    "source",
                ],
                scenes.rows.iter().map(|s| {
                    vec![
                        s.copies.to_string(),
                        s.triangles.to_string(),
                        s.proxies.into(),
                        format!("{} ({})", s.budget, s.boxes),
                        s.from.into(),
                        s.object_pixels.to_string(),
                        f2(s.nodes_per_ray),
                        f2(s.tests_per_ray),
                        f2(s.shadow_nodes_per_ray),
                        f1(s.cast_ms),
                        f1(s.distance_ms),
                        f2(s.pipelined_fps),
                        s.source.into(),
                    ]
                }),
            );
        }
    }
    o
}
