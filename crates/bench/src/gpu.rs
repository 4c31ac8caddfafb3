//! Section 3, the GPU module (paper Tables 2 and 3, section 6.3): on the largest generated
//! terrain, the distance stage's time by bounding level and triangle count for the two-pass
//! default, the single-pass variant and the `cpu` source, the readback, and the casting time
//! of `raster` after each, which says from which level the GPU stage stops being the
//! bottleneck; then the depth-precision table (reverse-Z vs Eq. 1 at far/near 1e3, 1e5, 1e7)
//! on the Puget Sound DEM.

use std::sync::Arc;

use anyhow::{Context, Result};
use hc_cast::{AnyField, BoundLevel, Method};
use hc_field::Pack;
use serde::Serialize;

use super::prep::PackInfo;
use super::rig::{Dist, Job, Rig, Views};
use super::{Plan, Progress};
use hc_pipeline::median;
use std::fmt::Write as _;

use crate::Results;
use crate::mem::bytes;
use crate::report::{absent, f1, f2, table};
use crate::stop::Section;

/// Levels whose mesh has at most this many triangles are measured (finer ones would take
/// lavapipe over a second a frame and most of a GPU's time for nothing new).
const MAX_TRIANGLES: u64 = 4_500_000;
/// ... and at least this many (coarser meshes start rays so early that `raster` approaches
/// `naive`, and the GPU's cost no longer changes).
const MIN_TRIANGLES: u64 = 2_000;

/// One bounding level.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct GpuRow {
    pub level: usize,
    pub triangles: usize,
    pub mesh_bytes: usize,
    /// Distance stage, two-pass (default), median ms per frame: pass 2 where `--pass2 auto`
    /// puts it on this device (`pass2_default`).
    pub two_pass_ms: f64,
    /// `auto`'s choice: "host" or "device".
    pub pass2_default: &'static str,
    /// The two-pass distance stage with pass 2 on the device (the full-screen pass).
    pub pass2_device_ms: f64,
    /// ... and on the host (from pass 1's surface image read back).
    pub pass2_host_ms: f64,
    /// Its submit-to-fence time (the device's work and the copy into the readback buffer).
    pub fence_ms: f64,
    /// Copying the mapped readback buffer into the distance buffer.
    pub readback_ms: f64,
    pub single_pass_ms: f64,
    pub cpu_ms: f64,
    /// `raster` casting after the two-pass buffer.
    pub raster_cast_ms: f64,
    /// `distance` where the GPU stage takes longer than the casting after it, else `cast`.
    pub bottleneck: &'static str,
}

/// One row of the precision table.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct PrecisionRow {
    pub far_over_near: f64,
    pub mode: &'static str,
    pub pixels: u64,
    pub max_early_m: f64,
    pub median_early_m: f64,
    pub violations: u64,
}

/// The section's results (empty without a Vulkan device).
#[derive(Serialize, Default)]
pub(crate) struct GpuSection {
    pub terrain: String,
    pub image: (u32, u32),
    pub levels: Vec<GpuRow>,
    /// The finest level at which the two-pass GPU stage is no slower than `raster`'s casting.
    pub stops_bounding_at_level: Option<usize>,
    pub precision_terrain: String,
    pub precision_level: usize,
    pub precision_cameras: usize,
    pub precision: Vec<PrecisionRow>,
    /// Why the section is empty, when it is.
    pub skipped: Option<String>,
}

/// Levels of a `side`^2 field's pyramid worth measuring.
fn levels_for(side: u32) -> Vec<usize> {
    let sizes = hc_field::pyramid_sizes(side, side);
    (1..=sizes.len())
        .filter(|&l| {
            let (w, d) = sizes[l - 1];
            let t = 2 * u64::from(w.max(2) - 1) * u64::from(d.max(2) - 1);
            (MIN_TRIANGLES..=MAX_TRIANGLES).contains(&t)
        })
        .collect()
}

/// Progress steps of this section.
pub(crate) fn steps(plan: &Plan, gpu: bool) -> u64 {
    if !gpu {
        return 0;
    }
    let side = plan.sizes.iter().copied().max().unwrap_or(0);
    levels_for(side).len() as u64 * u64::from(plan.rounds.min(2)) + 1
}

/// Runs the section.
pub(crate) fn run(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    progress: &Progress,
) -> Result<GpuSection> {
    let Some(gpu) = gpu else {
        return Ok(GpuSection {
            skipped: Some("no Vulkan device opened".into()),
            ..GpuSection::default()
        });
    };
    let Some(info) = packs
        .iter()
        .filter(|p| p.kind == "generated")
        .max_by_key(|p| p.samples())
    else {
        return Ok(GpuSection::default());
    };
    let pack = Pack::open(&info.path)?;
    let mut rig = Rig::new(plan, &pack, Some(gpu))?;
    let levels = levels_for(info.width.max(info.depth));
    let rounds = plan.rounds.min(2);
    // Per level: two-pass (ms, fence, readback, raster cast), single-pass ms, cpu ms, two-pass
    // with pass 2 on the device and on the host, per round.
    let mut got: Vec<Vec<[f64; 8]>> = vec![Vec::new(); levels.len()];
    let host_default = hc_gpu::Pass2::Auto.on_host(gpu.kind());
    for round in 0..rounds {
        for (k, &level) in levels.iter().enumerate() {
            progress.step(format!(
                "GPU module: level {level} (round {}/{rounds})",
                round + 1
            ));
            let job = |dist| Job {
                dist,
                ..Job::new(plan, Method::Raster, level, Views::Path(&plan.path))
            };
            let placed = |pass2| Dist::Gpu {
                variant: hc_gpu::Variant::TwoPass,
                eq1: false,
                pass2,
            };
            let (on_device, on_host) = (
                rig.run(&job(placed(hc_gpu::Pass2::Device)))
                    .context("GPU module, pass 2 on the device")?,
                rig.run(&job(placed(hc_gpu::Pass2::Host)))
                    .context("GPU module, pass 2 on the host")?,
            );
            let two = if host_default { &on_host } else { &on_device };
            let one = rig
                .run(&job(Dist::Gpu {
                    variant: hc_gpu::Variant::SinglePass,
                    eq1: false,
                    pass2: hc_gpu::Pass2::Auto,
                }))
                .context("GPU module, single-pass")?;
            let cpu = rig.run(&job(Dist::Cpu)).context("cpu distance source")?;
            let g = two.gpu.unwrap_or_default();
            got[k].push([
                two.distance_ms,
                g.gpu_ms,
                g.readback_ms,
                two.cast_ms,
                one.distance_ms,
                cpu.distance_ms,
                on_device.distance_ms,
                on_host.distance_ms,
            ]);
            progress.done();
        }
    }
    let mut rows = Vec::new();
    for (k, &level) in levels.iter().enumerate() {
        let col = |i: usize| median(&got[k].iter().map(|r| r[i]).collect::<Vec<_>>());
        let (triangles, mesh_bytes) = rig.mesh_size(level).unwrap_or((0, 0));
        let (two, cast) = (col(0), col(3));
        rows.push(GpuRow {
            level,
            triangles,
            mesh_bytes,
            two_pass_ms: two,
            pass2_default: if host_default { "host" } else { "device" },
            pass2_device_ms: col(6),
            pass2_host_ms: col(7),
            fence_ms: col(1),
            readback_ms: col(2),
            single_pass_ms: col(4),
            cpu_ms: col(5),
            raster_cast_ms: cast,
            bottleneck: if two > cast { "distance" } else { "cast" },
        });
    }
    let stops = rows
        .iter()
        .filter(|r| r.bottleneck == "cast")
        .map(|r| r.level)
        .min();
    drop(rig);

    progress.step("GPU module: depth precision");
    let (precision_terrain, precision_level, cams, precision) = precision(plan, packs, gpu)?;
    progress.done();
    Ok(GpuSection {
        terrain: info.name.clone(),
        image: plan.image,
        levels: rows,
        stops_bounding_at_level: stops,
        precision_terrain,
        precision_level,
        precision_cameras: cams,
        precision,
        skipped: None,
    })
}

/// The precision table on the Puget Sound DEM (a generated terrain if it is missing).
fn precision(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: &Arc<hc_gpu::Gpu>,
) -> Result<(String, usize, usize, Vec<PrecisionRow>)> {
    let Some(info) = packs
        .iter()
        .find(|p| p.name.starts_with("Puget"))
        .or_else(|| packs.first())
    else {
        return Ok((String::new(), 0, 0, Vec::new()));
    };
    let pack = Pack::open(&info.path)?;
    let field = pack.field();
    let (h_min, _) = field.height_range();
    let level = 3.min(pack.pyramid().len());
    let bound = BoundLevel::new(pack.pyramid(), level, field.cell() as f32, h_min)
        .context("precision: bounding level")?;
    let any = AnyField::new(field, pack.mipmap());
    let (w, h) = if plan.quick { (96, 64) } else { (192, 128) };
    let cams = hc_gpu::precision_cameras(field, w, h);
    let far = hc_gpu::precision_far(field);
    let mut module = hc_gpu::VulkanDistance::new(
        gpu.clone(),
        pack.pyramid(),
        field.cell(),
        h_min,
        hc_gpu::DepthMode::ReverseZ { near: far / 1e3 },
        1.0,
    )?;
    let rows = hc_gpu::measure_start_error(
        &mut module,
        &any,
        &bound,
        level,
        &cams,
        far,
        &[1e3, 1e5, 1e7],
    )?;
    Ok((
        info.name.clone(),
        level,
        cams.len(),
        rows.into_iter()
            .map(|r| PrecisionRow {
                far_over_near: r.ratio,
                mode: r.mode,
                pixels: r.pixels,
                max_early_m: r.max,
                median_early_m: r.median,
                violations: r.violations,
            })
            .collect(),
    ))
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(plan: &Plan, r: &Results) -> String {
    let mut o = String::new();
    o += "## The GPU module (paper Tables 2 and 3)\n\n";
    if let Some(gpu) = &r.gpu {
        gpu_markdown(&mut o, plan, r, gpu);
    } else {
        absent(&mut o, r, Section::Gpu);
    }
    o
}

fn gpu_markdown(o: &mut String, plan: &Plan, r: &Results, gpu: &GpuSection) {
    let (w, h) = plan.image;
    if let Some(why) = &gpu.skipped {
        let _ = writeln!(o, "Not measured: {why}.\n");
        return;
    }

    let _ = writeln!(
        o,
        "On {} at {w}x{h} ({}): distance-stage ms per frame by bounding level; the two-pass default's submit-to-fence time and the readback of the mapped buffer (Table 2: the display's download has no window to go to yet); `raster`'s casting after it.\n\n![gpu](gpu_levels.png)\n",
        gpu.terrain, r.machine.vulkan_device
    );
    table(
        o,
        &[
            "level",
            "triangles",
            "mesh bytes",
            "two-pass ms",
            "pass 2 on device / host ms",
            "fence ms",
            "readback ms",
            "single-pass ms",
            "cpu source ms",
            "raster cast ms",
            "bound by",
        ],
        gpu.levels.iter().map(|g| {
            vec![
                g.level.to_string(),
                g.triangles.to_string(),
                bytes(g.mesh_bytes as u64),
                f1(g.two_pass_ms),
                format!(
                    "{} / {} ({} by default)",
                    f1(g.pass2_device_ms),
                    f1(g.pass2_host_ms),
                    g.pass2_default
                ),
                f1(g.fence_ms),
                f2(g.readback_ms),
                f1(g.single_pass_ms),
                f1(g.cpu_ms),
                f1(g.raster_cast_ms),
                g.bottleneck.into(),
            ]
        }),
    );
    let _ = writeln!(
        o,
        "The GPU stage stops being the bottleneck at level {}.\n",
        gpu.stops_bounding_at_level
            .map_or("(none measured)".to_string(), |l| l.to_string())
    );
    let _ = writeln!(
        o,
        "### Depth precision\n\n{}, level {}, {} cameras; far = 4 x extent; how far before the exact entry into the bounding volume each starts the ray, and pixels past their true hit:\n",
        gpu.precision_terrain, gpu.precision_level, gpu.precision_cameras
    );
    table(
        o,
        &[
            "far/near",
            "mode",
            "pixels",
            "median early (m)",
            "max early (m)",
            "violations",
        ],
        gpu.precision.iter().map(|p| {
            vec![
                format!("{:.0e}", p.far_over_near),
                p.mode.into(),
                p.pixels.to_string(),
                f2(p.median_early_m),
                f1(p.max_early_m),
                p.violations.to_string(),
            ]
        }),
    );
}
