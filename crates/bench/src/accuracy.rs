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
use std::fmt::Write as _;

use crate::Results;
use crate::report::{absent, f1, table};
use crate::stop::Section;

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
    /// PSNR against the reference at one ray a pixel (exact hits, smooth normals): what the
    /// variant changes in the image, sampling aside.
    pub psnr_one_db: f64,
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
    /// Mip bias and texture filtering, on the same terrain draped with a generated colour
    /// texture, against a textured reference (their PSNRs are not comparable with `rows`').
    pub texture: Option<TextureAccuracy>,
}

/// The textured half of the section.
#[derive(Serialize, Default)]
pub(crate) struct TextureAccuracy {
    /// Texture side in texels (one texel per this many cells: `cells_per_texel`).
    pub texture_side: u32,
    pub cells_per_texel: f64,
    /// The 1-ray-a-pixel textured reference against the supersampled one.
    pub reference_psnr_db: f64,
    pub rows: Vec<AccuracyRow>,
}

struct Variant {
    label: String,
    group: &'static str,
    method: Method,
    params: RenderParams,
    level: usize,
    surface: SurfaceKind,
    effects: hc_cast::Effects,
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
        effects: hc_cast::Effects::BASIC,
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
    // Shading normals at a bounded cost: the hit cell's patch normal (4 reads, shaded in the
    // packets) against the smooth default (12 reads), to set beside the `raster` row.
    let mut cell = exact();
    cell.normals = hc_cast::NormalSource::Cell;
    cell.name = "cell normals".into();
    out.push(v(
        "raster, cell normals".into(),
        "normals",
        Method::Raster,
        cell,
    ));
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
    // The distance source and its variants; the GPU ones only where a device opened.
    let two_pass_eq1 = Dist::Gpu {
        variant: hc_gpu::Variant::TwoPass,
        eq1: true,
        pass2: hc_gpu::Pass2::Auto,
    };
    let single = Dist::Gpu {
        variant: hc_gpu::Variant::SinglePass,
        eq1: false,
        pass2: hc_gpu::Pass2::Auto,
    };
    for (label, group, dist, needs_gpu) in [
        ("raster, Eq. 1 depth", "depth", two_pass_eq1, true),
        ("raster, single-pass GPU", "depth", single, true),
        ("raster, cpu source", "source", Dist::Cpu, false),
    ] {
        if gpu || !needs_gpu {
            let mut x = v(label.into(), group, Method::Raster, exact());
            x.dist = dist;
            out.push(x);
        }
    }
    out
}

/// Progress steps of this section.
pub(crate) fn steps(plan: &Plan) -> u64 {
    let _ = plan;
    // References, variants; the texture, its references and its seven variants.
    // ... and the baked normals' bake and variant.
    2 + variants(3, 6, true).len() as u64 + 2 + 1 + 2 + 7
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
    let mut rig = Rig::new(plan, &pack, gpu)?;
    let level = rig.default_level();
    let (w, h) = plan.image;
    let cam = path_camera(plan, &pack, level, w, h)?;
    let cam_ss = path_camera(plan, &pack, level, 2 * w, 2 * h)?;
    let basic = hc_cast::Effects::BASIC;
    let refs = references(plan, &mut rig, level, &cam, &cam_ss, basic, progress)?;
    let vars = variants(level, pack.pyramid().len(), rig.has_gpu());
    let mut rows = measure(plan, &mut rig, level, &cam, &refs, vars, progress)?;
    drop(rig);
    rows.extend(baked_normals(
        plan, info, &pack, gpu, level, &cam, &refs, progress,
    )?);
    let texture = textured(plan, info, &pack, gpu, level, &cam, &cam_ss, progress)?;
    Ok(AccuracySection {
        terrain: info.name.clone(),
        image: plan.image,
        pixels: u64::from(w) * u64::from(h),
        reference_hits: refs.hits,
        reference_ms: refs.ms,
        reference_psnr_db: psnr(&refs.one.rgba, &refs.ss_rgba),
        rows,
        texture: Some(texture),
    })
}

/// The middle frame of the path, `w x h`.
fn path_camera(plan: &Plan, pack: &Pack, level: usize, w: u32, h: u32) -> Result<Camera> {
    path_camera_at(plan, pack, level, w, h, plan.frames / 2)
}

/// Frame `k` of the plan's path over `pack`, `w x h`.
pub(crate) fn path_camera_at(
    plan: &Plan,
    pack: &Pack,
    level: usize,
    w: u32,
    h: u32,
    k: u32,
) -> Result<Camera> {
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
        bound: hc_cast::BoundKind::Pyramid,
        level,
        effects: hc_cast::Effects::BASIC,
        surface: SurfaceKind::Bilinear,
        profile: 0,
        supersample: 1,
        auto: false,
        source: None,
    };
    let src = PathSource::new(
        plan.path.clone(),
        Some(plan.frames),
        base,
        Extent::of(pack.field()),
        1e5,
    )
    .map_err(|e| anyhow::anyhow!("camera path: {e}"))?;
    Ok(src.view(k).context("camera path: degenerate pose")?.camera)
}

fn job<'c>(
    plan: &Plan,
    level: usize,
    cam: &'c Camera,
    method: Method,
    frames: u32,
    effects: hc_cast::Effects,
) -> Job<'c> {
    Job {
        effects,
        size: (cam.width, cam.height),
        frames,
        capture: true,
        ..Job::new(plan, method, level, Views::Fixed(cam))
    }
}

/// The reference frame at one ray a pixel and the 2x2-supersampled reference image.
struct References {
    one: hc_pipeline::Capture,
    ss_rgba: Vec<u8>,
    hits: u64,
    ms: f64,
}

fn references(
    plan: &Plan,
    rig: &mut Rig<'_>,
    level: usize,
    cam: &Camera,
    cam_ss: &Camera,
    effects: hc_cast::Effects,
    progress: &Progress,
) -> Result<References> {
    let what = if effects.texture { "textured " } else { "" };
    progress.step(format!("accuracy: {what}reference"));
    let one = rig.run(&job(plan, level, cam, Method::Reference, 1, effects))?;
    progress.done();
    progress.step(format!("accuracy: {what}supersampled reference (2x2)"));
    let ss = rig.run(&job(plan, level, cam_ss, Method::Reference, 1, effects))?;
    let mut ss_rgba = Vec::new();
    hc_pipeline::downsample_into(
        &ss.capture.unwrap_or_default().rgba,
        cam_ss.width,
        2,
        &mut ss_rgba,
    );
    progress.done();
    Ok(References {
        one: one.capture.unwrap_or_default(),
        ss_rgba,
        hits: one.hits,
        ms: one.cast_ms,
    })
}

/// Every variant against the references, with the Pareto front marked.
fn measure(
    plan: &Plan,
    rig: &mut Rig<'_>,
    level: usize,
    cam: &Camera,
    refs: &References,
    vars: Vec<Variant>,
    progress: &Progress,
) -> Result<Vec<AccuracyRow>> {
    let mut rows = Vec::new();
    let frames = plan.frames.max(3);
    for var in vars {
        progress.step(format!("accuracy: {}", var.label));
        let out = rig
            .run(&Job {
                params: var.params.clone(),
                level: var.level,
                surface: var.surface,
                dist: var.dist,
                ..job(plan, level, cam, var.method, frames, var.effects)
            })
            .with_context(|| format!("accuracy: {}", var.label))?;
        let cap = out.capture.clone().unwrap_or_default();
        let (mut wrong, mut far, mut rel) = (0u64, 0u64, Vec::new());
        for (&t, &r) in cap.t_hit.iter().zip(&refs.one.t_hit) {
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
            median_rel_error: hc_pipeline::median(&rel),
            max_rel_error: rel.last().copied().unwrap_or(0.0),
            psnr_db: psnr(&cap.rgba, &refs.ss_rgba),
            psnr_one_db: psnr(&cap.rgba, &refs.one.rgba),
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
    Ok(rows)
}

/// Largest side of the generated texture.
const TEXTURE_SIDE: u32 = 4096;

/// A colour texture for `field`: the elevation ramp of the terrain under each texel, times a
/// per-texel brightness in 0.55..1 from a hash (detail finer than a pixel in the distance, so
/// that texture filtering and the mip bias show in the image).
fn texture_rgba(field: &hc_field::HeightField, side_x: u32, side_z: u32) -> Vec<u8> {
    let (lo, hi) = field.height_range();
    let span = (hi - lo).max(1e-3);
    let (w, d) = (field.width(), field.depth());
    let mut out = Vec::with_capacity(4 * side_x as usize * side_z as usize);
    for j in 0..side_z {
        let row = ((u64::from(j) * u64::from(d - 1)) / u64::from(side_z.max(2) - 1)) as u32;
        for i in 0..side_x {
            let col = ((u64::from(i) * u64::from(w - 1)) / u64::from(side_x.max(2) - 1)) as u32;
            let x = (field.grid().get(col, row) - lo) / span;
            let base = [
                0.25 + 0.55 * x,
                0.45 + 0.35 * x * x,
                0.18 + 0.70 * x * x * x,
            ];
            let mut hsh = (u64::from(i) << 32 | u64::from(j)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            hsh ^= hsh >> 29;
            hsh = hsh.wrapping_mul(0xBF58_476D_1CE4_E5B9);
            let k = 0.55 + 0.45 * ((hsh >> 40) as f32 / (1u64 << 24) as f32);
            out.extend(base.map(|c| (c * k * 255.0).clamp(0.0, 255.0) as u8));
            out.push(255);
        }
    }
    out
}

/// The `baked` normal source against the same references: on a copy of the pack with normals
/// baked (`prep --normals`; the field, hence every reference, is the same), removed after.
#[allow(clippy::too_many_arguments)]
fn baked_normals(
    plan: &Plan,
    info: &PackInfo,
    pack: &Pack,
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    level: usize,
    cam: &Camera,
    refs: &References,
    progress: &Progress,
) -> Result<Vec<AccuracyRow>> {
    progress.step("accuracy: baking normals".to_string());
    let path = info.path.with_extension("normals.hcf");
    hc_prep::build_and_write(
        pack.field(),
        None,
        &hc_prep::Bake {
            normals: true,
            ..Default::default()
        },
        format!("{} with baked normals", info.name),
        &path,
        false,
    )?;
    progress.done();
    let result = (|| {
        let npack = Pack::open(&path)?;
        let mut rig = Rig::new(plan, &npack, gpu)?;
        let mut p = RenderParams::exact();
        p.normals = hc_cast::NormalSource::Baked;
        p.name = "baked normals".into();
        let var = Variant {
            label: "raster, baked normals".into(),
            group: "normals",
            method: Method::Raster,
            params: p,
            level,
            surface: SurfaceKind::Bilinear,
            effects: hc_cast::Effects::BASIC,
            dist: Dist::GPU,
            preset: false,
        };
        measure(plan, &mut rig, level, cam, refs, vec![var], progress)
    })();
    let _ = std::fs::remove_file(&path);
    result
}

/// Mip bias and texture filtering on the terrain draped with a generated texture (built in
/// memory with its mips): the pack is rebuilt with it (beside the others, removed with them), and compared with a textured
/// reference sampled at level 0 (2x2 supersampled).
#[allow(clippy::too_many_arguments)]
fn textured(
    plan: &Plan,
    info: &PackInfo,
    pack: &Pack,
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    level: usize,
    cam: &Camera,
    cam_ss: &Camera,
    progress: &Progress,
) -> Result<TextureAccuracy> {
    progress.step("accuracy: draping a generated texture");
    let field = pack.field();
    let (w, d) = (field.width(), field.depth());
    let scale = f64::from(TEXTURE_SIDE) / f64::from(w.max(d));
    let (tw, td) = if scale < 1.0 {
        (
            ((f64::from(w - 1) * scale) as u32 + 1).max(2),
            ((f64::from(d - 1) * scale) as u32 + 1).max(2),
        )
    } else {
        (w, d)
    };
    let rgba = texture_rgba(field, tw, td);
    let tex = hc_field::Texture::from_rgba8(tw, td, rgba, TEXTURE_SIDE);
    let tex_pack_path = info.path.with_extension("textured.hcf");
    hc_prep::build_and_write(
        field,
        Some(&tex),
        &hc_prep::Bake::default(),
        format!("{} with a generated texture ({tw} x {td})", info.name),
        &tex_pack_path,
        false,
    )?;
    progress.done();
    let result = (|| {
        let tpack = Pack::open(&tex_pack_path)?;
        let mut rig = Rig::new(plan, &tpack, gpu)?;
        let tex_ref = hc_cast::Effects {
            texture: true,
            mip: false,
            ..hc_cast::Effects::BASIC
        };
        let refs = references(plan, &mut rig, level, cam, cam_ss, tex_ref, progress)?;
        let with_mip = hc_cast::Effects {
            mip: true,
            ..tex_ref
        };
        let mut vars = Vec::new();
        for bias in [-1.0f32, 0.0, 1.0, 2.0] {
            let mut p = RenderParams::exact();
            p.mip_bias = bias;
            p.name = format!("mip bias {bias}");
            vars.push(Variant {
                label: format!("raster, mips, bias {bias}"),
                group: "mip bias",
                method: Method::Raster,
                params: p,
                level,
                surface: SurfaceKind::Bilinear,
                effects: with_mip,
                dist: Dist::GPU,
                preset: false,
            });
        }
        vars.push(Variant {
            label: "raster, no mips (level 0)".into(),
            group: "mip bias",
            method: Method::Raster,
            params: RenderParams::exact(),
            level,
            surface: SurfaceKind::Bilinear,
            effects: tex_ref,
            dist: Dist::GPU,
            preset: false,
        });
        for p in [RenderParams::balanced(), RenderParams::fast()] {
            vars.push(Variant {
                label: format!("raster, mips, {}", p.name),
                group: "profile",
                method: Method::Raster,
                params: p,
                level,
                surface: SurfaceKind::Bilinear,
                effects: with_mip,
                dist: Dist::GPU,
                preset: true,
            });
        }
        let rows = measure(plan, &mut rig, level, cam, &refs, vars, progress)?;
        Ok(TextureAccuracy {
            texture_side: tw.max(td),
            cells_per_texel: f64::from(w.max(d) - 1) / f64::from(tw.max(td) - 1),
            reference_psnr_db: psnr(&refs.one.rgba, &refs.ss_rgba),
            rows,
        })
    })();
    let _ = std::fs::remove_file(&tex_pack_path);
    result
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(plan: &Plan, r: &Results) -> String {
    let (w, h) = plan.image;
    let mut o = String::new();
    o += "## Accuracy against time\n\n";
    if r.accuracy.is_none() {
        absent(&mut o, r, Section::Accuracy);
    }
    if let Some(a) = r.accuracy.as_ref().filter(|a| !a.rows.is_empty()) {
        let _ = writeln!(
            o,
            "{} at {w}x{h}, the path's middle frame; {} of {} pixels hit in the reference ({:.0} ms a frame); the reference at one ray a pixel is {:.1} dB from the supersampled one (the ceiling without anti-aliasing).\n\n![pareto](accuracy_pareto.png)\n",
            a.terrain, a.reference_hits, a.pixels, a.reference_ms, a.reference_psnr_db
        );
        accuracy_table(&mut o, &a.rows);
        if let Some(t) = &a.texture {
            let _ = writeln!(
                o,
                "### Texture: mip bias and filtering\n\nThe same frame with the terrain draped in a generated {0}^2 colour texture ({1:.1} cells a texel; fine per-texel detail, so that filtering shows), against a textured reference sampled at mip level 0, 2x2 supersampled; the reference at one ray a pixel is {2:.1} dB from it.\n\n![texture](accuracy_texture.png)\n",
                t.texture_side, t.cells_per_texel, t.reference_psnr_db
            );
            accuracy_table(&mut o, &t.rows);
        }
    }
    o
}

fn accuracy_table(o: &mut String, rows: &[AccuracyRow]) {
    table(
        o,
        &[
            "variant",
            "group",
            "frame ms",
            "cast ms",
            "distance ms",
            "hit/miss wrong",
            ">1% off",
            "median rel. error",
            "max rel. error",
            "PSNR dB",
            "PSNR vs 1-ray ref.",
            "front",
        ],
        rows.iter().map(|x| {
            vec![
                x.label.clone(),
                x.group.into(),
                f1(x.frame_ms),
                f1(x.cast_ms),
                f1(x.distance_ms),
                x.hit_miss_wrong.to_string(),
                x.far_off.to_string(),
                format!("{:.2e}", x.median_rel_error),
                format!("{:.2e}", x.max_rel_error),
                f1(x.psnr_db),
                f1(x.psnr_one_db),
                if x.pareto { "yes" } else { "" }.into(),
            ]
        }),
    );
}
