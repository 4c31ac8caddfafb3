//! Section 4, what accuracy costs in time: every method and profile variant (bounding level,
//! reconstruction distance, height planes vs bilinear patches, triangles, margins, Eq. 1 vs
//! reverse-Z, the distance source, the presets) renders one frame of the path on the largest
//! generated terrain, and is compared with `reference` (f64, exhaustive): pixels with a hit
//! where the reference misses or the reverse, pixels whose hit is more than 1% away, the
//! hit-distance error, and the image error as PSNR against a 2x2-supersampled reference image.
//! Plotted against frame time (distance + cast, sequential) with the Pareto front.

use std::sync::Arc;

use anyhow::{Context, Result};
use hc_cast::{Camera, Method, RenderParams, SurfaceKind};
use hc_field::Pack;
use hc_pipeline::{Extent, PathSource, View};
use serde::Serialize;

use super::prep::PackInfo;
use super::rig::{Dist, Job, Rig, Views};
use super::{Plan, Progress};

/// One variant against the reference.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct AccuracyRow {
    pub label: String,
    /// What the variant changes: method, profile, reconstruction, surface, level, margin,
    /// depth, source.
    pub group: &'static str,
    pub method: &'static str,
    pub profile: String,
    pub level: usize,
    pub source: &'static str,
    /// Median distance + cast per frame, sequential, ms.
    pub frame_ms: f64,
    pub cast_ms: f64,
    pub distance_ms: f64,
    /// Pixels that hit where the reference misses, or miss where it hits.
    pub hit_miss_wrong: u64,
    /// Pixels whose hit is more than 1% of its distance away from the reference's.
    pub far_off: u64,
    /// Median and largest relative hit-distance error over pixels both hit.
    pub median_rel_error: f64,
    pub max_rel_error: f64,
    /// PSNR of the image against the supersampled reference (dB; capped at 99 when equal).
    pub psnr_db: f64,
    /// On the Pareto front of (frame time, PSNR).
    pub pareto: bool,
    /// A preset of `profiles/` (marked on the plot).
    pub preset: bool,
}

/// The section's results.
#[derive(Serialize, Default)]
pub(crate) struct AccuracySection {
    pub terrain: String,
    pub image: (u32, u32),
    pub pixels: u64,
    pub reference_hits: u64,
    pub reference_ms: f64,
    /// PSNR of the 1-ray-a-pixel reference itself against the supersampled one: the best any
    /// method can reach without anti-aliasing.
    pub reference_psnr_db: f64,
    pub rows: Vec<AccuracyRow>,
    /// Variants the run could not measure, and why.
    pub not_measured: Vec<String>,
}

struct Variant {
    label: String,
    group: &'static str,
    method: Method,
    params: RenderParams,
    level: usize,
    surface: SurfaceKind,
    dist: Dist,
    preset: bool,
}

fn variants(default_level: usize, levels: usize, gpu: bool) -> Vec<Variant> {
    let v = |label: String, group, method, params: RenderParams| Variant {
        label,
        group,
        method,
        params,
        level: default_level,
        surface: SurfaceKind::Bilinear,
        dist: Dist::GPU,
        preset: false,
    };
    let exact = RenderParams::exact;
    let mut out = Vec::new();
    for m in [
        Method::Naive,
        Method::Coherence,
        Method::Quadtree,
        Method::Raster,
        Method::Hybrid,
    ] {
        out.push(v(m.name().to_string(), "method", m, exact()));
    }
    for p in RenderParams::presets() {
        let mut x = v(format!("hybrid, {}", p.name), "profile", Method::Hybrid, p);
        x.preset = true;
        out.push(x);
    }
    for px in [8.0f32, 2.0, 0.5, 0.25] {
        let mut p = exact();
        p.plane_beyond_px = px;
        p.name = format!("planes beyond {px} px");
        out.push(v(
            format!("hybrid, planes beyond {px} px"),
            "reconstruction",
            Method::Hybrid,
            p,
        ));
    }
    let mut tri = v(
        "hybrid, triangles".into(),
        "surface",
        Method::Hybrid,
        exact(),
    );
    tri.surface = SurfaceKind::Triangles;
    out.push(tri);
    for level in [default_level.saturating_sub(1), default_level + 1] {
        if level >= 1 && level <= levels && level != default_level {
            let mut x = v(
                format!("raster, level {level}"),
                "level",
                Method::Raster,
                exact(),
            );
            x.level = level;
            out.push(x);
        }
    }
    for scale in [2.0f32, 8.0] {
        let mut p = exact();
        p.margin_scale = scale;
        p.name = format!("margin x{scale}");
        out.push(v(
            format!("raster, margin x{scale}"),
            "margin",
            Method::Raster,
            p,
        ));
    }
    if gpu {
        let mut x = v(
            "raster, Eq. 1 depth".into(),
            "depth",
            Method::Raster,
            exact(),
        );
        x.dist = Dist::Gpu {
            variant: hc_gpu::Variant::TwoPass,
            eq1: true,
        };
        out.push(x);
        let mut x = v(
            "raster, single-pass GPU".into(),
            "depth",
            Method::Raster,
            exact(),
        );
        x.dist = Dist::Gpu {
            variant: hc_gpu::Variant::SinglePass,
            eq1: false,
        };
        out.push(x);
    }
    let mut x = v(
        "raster, cpu source".into(),
        "source",
        Method::Raster,
        exact(),
    );
    x.dist = Dist::Cpu;
    out.push(x);
    out
}

/// Progress steps of this section.
pub(crate) fn steps(plan: &Plan) -> u64 {
    let _ = plan;
    2 + variants(3, 6, true).len() as u64
}

/// PSNR of RGB between two RGBA8 images (99 dB when equal).
fn psnr(a: &[u8], b: &[u8]) -> f64 {
    let (mut se, mut n) = (0.0f64, 0u64);
    for (pa, pb) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for c in 0..3 {
            let d = f64::from(pa[c]) - f64::from(pb[c]);
            se += d * d;
            n += 1;
        }
    }
    if se == 0.0 || n == 0 {
        return 99.0;
    }
    (10.0 * (255.0f64 * 255.0 / (se / n as f64)).log10()).min(99.0)
}

/// Runs the section.
pub(crate) fn run(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    progress: &Progress,
) -> Result<AccuracySection> {
    let Some(info) = packs
        .iter()
        .filter(|p| p.kind == "generated")
        .max_by_key(|p| p.samples())
    else {
        return Ok(AccuracySection::default());
    };
    let pack = Pack::open(&info.path)?;
    let mut rig = Rig::new(&pack, gpu)?;
    let level = rig.default_level();
    let (w, h) = plan.image;
    let camera_at = |w: u32, h: u32| -> Result<Camera> {
        let base = View {
            camera: Camera::look_at(
                glam::DVec3::new(0.0, 1.0, 0.0),
                glam::DVec3::ZERO,
                45.0,
                w,
                h,
            )
            .context("camera")?,
            method: Method::Reference,
            level,
            effects: hc_cast::Effects::BASIC,
            surface: SurfaceKind::Bilinear,
        };
        let src = PathSource::new(
            plan.path.clone(),
            Some(plan.frames),
            base,
            Extent::of(pack.field()),
            1e5,
        )
        .map_err(|e| anyhow::anyhow!("camera path: {e}"))?;
        Ok(src
            .view(plan.frames / 2)
            .context("camera path: degenerate pose")?
            .camera)
    };
    let cam = camera_at(w, h)?;
    let cam_ss = camera_at(2 * w, 2 * h)?;
    fn job<'c>(plan: &Plan, level: usize, cam: &'c Camera, method: Method, frames: u32) -> Job<'c> {
        Job {
            method,
            params: RenderParams::exact(),
            level,
            surface: SurfaceKind::Bilinear,
            dist: Dist::GPU,
            views: Views::Fixed(cam),
            size: (cam.width, cam.height),
            frames,
            threads: plan.threads,
            pipelined: false,
            capture: true,
        }
    }
    progress.step("accuracy: reference");
    let reference = rig.run(&job(plan, level, &cam, Method::Reference, 1))?;
    let ref_cap = reference.capture.clone().unwrap_or_default();
    progress.done();
    progress.step("accuracy: supersampled reference (2x2)");
    let ss = rig.run(&job(plan, level, &cam_ss, Method::Reference, 1))?;
    let mut ss_rgba = Vec::new();
    hc_pipeline::downsample_into(&ss.capture.unwrap_or_default().rgba, 2 * w, 2, &mut ss_rgba);
    progress.done();
    let mut rows = Vec::new();
    let frames = plan.frames.max(3);
    for var in variants(level, pack.pyramid().len(), rig.has_gpu()) {
        progress.step(format!("accuracy: {}", var.label));
        let out = rig
            .run(&Job {
                params: var.params.clone(),
                level: var.level,
                surface: var.surface,
                dist: var.dist,
                ..job(plan, level, &cam, var.method, frames)
            })
            .with_context(|| format!("accuracy: {}", var.label))?;
        let cap = out.capture.clone().unwrap_or_default();
        let (mut wrong, mut far, mut rel) = (0u64, 0u64, Vec::new());
        for (&t, &r) in cap.t_hit.iter().zip(&ref_cap.t_hit) {
            match (t >= 0.0, r >= 0.0) {
                (true, true) => {
                    let e = f64::from((t - r).abs()) / f64::from(r).max(1e-6);
                    if e > 0.01 {
                        far += 1;
                    }
                    rel.push(e);
                }
                (a, b) if a != b => wrong += 1,
                _ => {}
            }
        }
        rel.sort_by(f64::total_cmp);
        rows.push(AccuracyRow {
            label: var.label,
            group: var.group,
            method: var.method.name(),
            profile: var.params.name.clone(),
            level: var.level,
            source: out.source,
            frame_ms: out.frame_ms,
            cast_ms: out.cast_ms,
            distance_ms: out.distance_ms,
            hit_miss_wrong: wrong,
            far_off: far,
            median_rel_error: rel.get(rel.len() / 2).copied().unwrap_or(0.0),
            max_rel_error: rel.last().copied().unwrap_or(0.0),
            psnr_db: psnr(&cap.rgba, &ss_rgba),
            pareto: false,
            preset: var.preset,
        });
        progress.done();
    }
    // The front: no other variant is at least as fast and at least as accurate, and better in
    // one. PSNRs within PSNR_TIE are the same image for this purpose: exact methods differ
    // only in a few f32 decision-boundary pixels, worth thousandths of a dB.
    const PSNR_TIE: f64 = 0.05;
    let front: Vec<bool> = rows
        .iter()
        .map(|a| {
            !rows.iter().any(|b| {
                b.frame_ms <= a.frame_ms
                    && b.psnr_db >= a.psnr_db - PSNR_TIE
                    && (b.frame_ms < a.frame_ms || b.psnr_db > a.psnr_db + PSNR_TIE)
            })
        })
        .collect();
    for (r, f) in rows.iter_mut().zip(front) {
        r.pareto = f;
    }
    Ok(AccuracySection {
        terrain: info.name.clone(),
        image: plan.image,
        pixels: u64::from(w) * u64::from(h),
        reference_hits: reference.hits,
        reference_ms: reference.cast_ms,
        reference_psnr_db: psnr(&ref_cap.rgba, &ss_rgba),
        rows,
        not_measured: vec![
            "mip bias: the benchmark terrains carry no colour texture, so the bias changes nothing here"
                .into(),
        ],
    })
}
