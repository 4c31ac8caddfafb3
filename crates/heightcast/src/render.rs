//! `heightcast render`: headless rendering of a pack to a PNG.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use glam::DVec3;
use hc_cast::{Camera, Method, RenderParams, SurfaceKind};
use hc_field::Pack;
use hc_pipeline::{
    CameraPath, Capture, CpuDistanceStage, DistanceStage, ExactDistance, Extent, FixedSource,
    FrameSource, FrameStats, JsonLines, NullSink, Observer, PathSource, PipelineConfig,
    PngSequence, Sink, StageError, Stages, TileCaster, View, run_pipelined, run_sequential,
};

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum Surface {
    /// Bilinear patch per cell.
    Bilinear,
    /// Two triangles per cell.
    Triangles,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub(crate) enum DistanceArg {
    /// The GPU module if a Vulkan device opens, else the `cpu` source (saying so).
    Auto,
    /// The GPU module (Vulkan); an error when no device opens.
    Vulkan,
    /// Exact entry into the level-L bounding volume, on the CPU.
    Cpu,
}

/// A scene file (`configs/*.toml`): which pack, what effects, where the camera is.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Scene {
    /// The pack, relative to the scene file.
    pack: PathBuf,
    /// Effects to compute; anything not listed is neither computed nor loaded.
    effects: Vec<String>,
    /// Fog distance (world units) when `fog` is listed.
    #[serde(default = "default_fog")]
    fog_distance: f32,
    /// Camera.
    camera: Option<SceneCamera>,
}

fn default_fog() -> f32 {
    1e5
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneCamera {
    eye: [f64; 3],
    target: [f64; 3],
    #[serde(default = "default_fov")]
    fov: f64,
}

fn default_fov() -> f64 {
    45.0
}

#[derive(Args)]
pub(crate) struct RenderArgs {
    /// The pack to render, or a scene file (.toml) naming one.
    pack: PathBuf,
    /// Output PNG (the last frame); not needed with --out-dir or --sink null.
    #[arg(short, long, required_unless_present_any = ["out_dir", "sink"])]
    output: Option<PathBuf>,
    /// Write every frame as DIR/frame_NNNNN.png (the PNG-sequence sink).
    #[arg(long, conflicts_with = "sink")]
    out_dir: Option<PathBuf>,
    /// The display stage's sink: `null` discards frames (benchmarks).
    #[arg(long, value_parser = ["null"])]
    sink: Option<String>,
    /// Camera path (configs/paths/*.toml): the camera of every frame; --frames overrides the
    /// path's frame count.
    #[arg(long, conflicts_with_all = ["eye", "pos"])]
    path: Option<PathBuf>,
    /// Run the stages one after the other instead of as a pipeline (same images).
    #[arg(long)]
    sequential: bool,
    /// Workspaces in the pipeline's ring (at least 3).
    #[arg(long, default_value_t = 3)]
    workspaces: usize,
    /// Write every frame's statistics as JSON lines (stage times, idle times, tile timings,
    /// the bounding stage): the terminal profiler's input.
    #[arg(long)]
    stats_jsonl: Option<PathBuf>,
    /// Eye position X,Y,Z (world units); with --target.
    #[arg(long, value_parser = parse_vec3, requires = "target")]
    eye: Option<DVec3>,
    /// Point looked at X,Y,Z; with --eye.
    #[arg(long, value_parser = parse_vec3, requires = "eye")]
    target: Option<DVec3>,
    /// Eye position X,Y,Z for --yaw/--pitch.
    #[arg(long, value_parser = parse_vec3, conflicts_with = "eye")]
    pos: Option<DVec3>,
    /// Heading in degrees (0 looks along +z, 90 along +x).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    yaw: f64,
    /// Elevation in degrees (negative looks down).
    #[arg(long, default_value_t = -20.0, allow_negative_numbers = true)]
    pitch: f64,
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = 45.0)]
    fov: f64,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "800x600", value_parser = parse_size)]
    size: (u32, u32),
    /// Traversal method.
    #[arg(long, default_value = "hybrid", value_parser = ["naive", "coherence", "quadtree", "raster", "hybrid", "oracle", "reference"])]
    method: String,
    /// Where t_start comes from (raster, hybrid).
    #[arg(long, value_enum, default_value_t = DistanceArg::Auto)]
    distance: DistanceArg,
    /// How the GPU module makes the distance buffer: `two-pass` (depth, then distance from a
    /// 3x3 neighbourhood; the default) or `single-pass` (paper section 6.3.3, for comparison).
    #[arg(long, default_value = "two-pass", value_parser = ["two-pass", "single-pass"])]
    gpu_variant: String,
    /// The Vulkan device: one whose name contains this (default: discrete, then integrated,
    /// then a CPU implementation). `HEIGHTCAST_VALIDATION=1` turns the validation layer on.
    #[arg(long)]
    device: Option<String>,
    /// Render profile: a preset (exact, balanced, fast) or a TOML file like profiles/*.toml.
    #[arg(long, default_value = "exact")]
    profile: String,
    /// Pyramid level of the bounding volume (overrides the profile).
    #[arg(long)]
    level: Option<usize>,
    /// Surface between samples.
    #[arg(long, value_enum, default_value_t = Surface::Bilinear)]
    surface: Surface,
    /// Render this many frames (timings are over all of them); default 1, or the path's count.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    frames: Option<u32>,
    /// Tile size in pixels (overrides the profile).
    #[arg(long)]
    tile: Option<u32>,
    /// Threads of the `cpu` distance source (default 1: it runs on the GPU/display thread,
    /// where the GPU module will).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    distance_threads: u16,
    /// Casting threads (default: the profile's, where 0 means one per core).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: Option<u16>,
    /// Write the hit distance per pixel (raw little-endian f32, row 0 at the top, -1 for a miss).
    #[arg(long)]
    dist_out: Option<PathBuf>,
    /// Write timings and statistics as one JSON object.
    #[arg(long)]
    stats_json: Option<PathBuf>,
    /// Effects, comma-separated (normals, texture, mip, traced-shadows, fog, sky); overrides the
    /// scene's list. Default for a pack: normals and sky, plus texture and mip if it has one.
    #[arg(long, value_delimiter = ',')]
    effects: Option<Vec<String>>,
    /// Anti-aliasing: cast N x N rays per pixel (the distance buffer N times larger each way).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4))]
    supersample: u32,
}

/// A preset by name, or a profile file.
fn load_profile(spec: &str) -> Result<RenderParams> {
    if let Some(p) = RenderParams::preset(spec) {
        return Ok(p);
    }
    let text = std::fs::read_to_string(spec).with_context(|| {
        format!("{spec}: not a preset (exact, balanced, fast) and cannot be read as a profile file")
    })?;
    toml::from_str(&text).map_err(|e| anyhow::anyhow!("{spec}: bad profile: {}", e.message()))
}

fn parse_vec3(s: &str) -> Result<DVec3, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{s}' is not X,Y,Z"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(DVec3::new(*x, *y, *z)),
        _ => Err(format!("'{s}' is not X,Y,Z")),
    }
}

pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT"))?;
    let (w, h): (u32, u32) = (
        w.parse().map_err(|_| format!("bad width in '{s}'"))?,
        h.parse().map_err(|_| format!("bad height in '{s}'"))?,
    );
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(format!("image size '{s}' must be 1..16384 a side"));
    }
    Ok((w, h))
}

/// min / median / max of a list of milliseconds.
fn summary_of(v: &mut [f64]) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let med = if v.is_empty() { 0.0 } else { v[v.len() / 2] };
    serde_json::json!({ "min": v.first().copied().unwrap_or(0.0), "median": med, "max": v.last().copied().unwrap_or(0.0) })
}

pub(crate) fn run(a: &RenderArgs) -> Result<()> {
    let method =
        Method::from_name(&a.method).with_context(|| format!("unknown --method '{}'", a.method))?;
    for out in [
        a.output.as_ref(),
        a.dist_out.as_ref(),
        a.stats_json.as_ref(),
        a.stats_jsonl.as_ref(),
    ]
    .into_iter()
    .flatten()
    {
        if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty())
            && !dir.is_dir()
        {
            bail!(
                "{}: cannot write: output directory does not exist",
                out.display()
            );
        }
    }
    if let Some(dir) = &a.out_dir
        && !dir.is_dir()
    {
        bail!("{}: not a directory (--out-dir)", dir.display());
    }
    if a.workspaces < 3 {
        bail!(
            "--workspaces must be at least 3 (one per stage), got {}",
            a.workspaces
        );
    }
    let (pack_path, scene) = if a.pack.extension().is_some_and(|e| e == "toml") {
        let text = std::fs::read_to_string(&a.pack)
            .with_context(|| format!("{}: cannot read", a.pack.display()))?;
        let scene: Scene = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: bad scene: {}", a.pack.display(), e.message()))?;
        let base = a.pack.parent().unwrap_or(std::path::Path::new("."));
        (base.join(&scene.pack), Some(scene))
    } else {
        (a.pack.clone(), None)
    };
    let pack = Pack::open(&pack_path)?;
    let field = pack.field();
    let ss = a.supersample;
    let (w, h) = (a.size.0 * ss, a.size.1 * ss);
    let fog_distance = scene.as_ref().map_or(1e5, |s| s.fog_distance);
    let effect_names: Vec<String> = match (&a.effects, &scene) {
        (Some(list), _) => list.clone(),
        (None, Some(s)) => s.effects.clone(),
        (None, None) if pack.texture().is_some() => ["normals", "sky", "texture", "mip"]
            .map(String::from)
            .to_vec(),
        (None, None) => ["normals", "sky"].map(String::from).to_vec(),
    };
    let effects =
        hc_cast::Effects::from_names(effect_names.iter().map(String::as_str), fog_distance)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    // The texture and the shadow mask are touched only when listed; otherwise their mapped
    // pages are never read.
    let shadow_mask = if effects.baked_shadows {
        Some(pack.shadows().with_context(|| {
            format!(
                "{}: effect 'baked-shadows' listed but the pack has none (prep --bake-shadows)",
                pack_path.display()
            )
        })?)
    } else {
        None
    };
    let texture = if effects.texture {
        Some(pack.texture().with_context(|| {
            format!(
                "{}: effect 'texture' listed but the pack has no texture",
                pack_path.display()
            )
        })?)
    } else {
        None
    };
    let (ex, ez) = field.extent_xz();
    let hdr = pack.header();
    let (h_min, h_max) = (f64::from(hdr.h_min), f64::from(hdr.h_max));
    let scene_cam = scene.as_ref().and_then(|s| s.camera.as_ref());
    let cam = match (a.eye, a.target, a.pos, scene_cam) {
        (Some(eye), Some(target), _, _) => Camera::look_at(eye, target, a.fov, w, h)
            .context("--eye and --target are the same point")?,
        (None, None, None, Some(c)) => {
            Camera::look_at(DVec3::from(c.eye), DVec3::from(c.target), c.fov, w, h)
                .context("scene camera: eye and target are the same point")?
        }
        (_, _, Some(pos), _) => Camera {
            eye: pos,
            yaw: a.yaw.to_radians(),
            pitch: a.pitch.to_radians(),
            fov_y: a.fov.to_radians(),
            width: w,
            height: h,
        },
        _ => {
            // Default view: from beyond the south edge looking north (east to the right), high
            // enough that the field fills most of the frame.
            let centre = DVec3::new(ex / 2.0, (h_min + h_max) / 2.0, ez * 0.45);
            let span = ex.max(ez);
            let eye = DVec3::new(ex * 0.5, h_max + 0.5 * span, ez / 2.0 + 0.8 * span);
            Camera::look_at(eye, centre, a.fov, w, h).context("degenerate default camera")?
        }
    };
    if !(a.fov > 0.0 && a.fov < 180.0) {
        bail!("--fov must be between 0 and 180 degrees");
    }
    let mut params = load_profile(&a.profile)?;
    if let Some(l) = a.level {
        params.level = l;
    }
    if let Some(t) = a.tile {
        params.tile = t;
    }
    params
        .validate()
        .map_err(|e| anyhow::anyhow!("profile {}: {e}", a.profile))?;
    let level = params.level_for(field.width().max(field.depth()), pack.pyramid().len());
    if method.needs_distance() && (level == 0 || level > pack.pyramid().len()) {
        bail!(
            "{}: no pyramid level {level} (the pack has {})",
            pack_path.display(),
            pack.pyramid().len()
        );
    }
    let kind = match a.surface {
        Surface::Bilinear => SurfaceKind::Bilinear,
        Surface::Triangles => SurfaceKind::Triangles,
    };
    let view = View {
        camera: cam,
        method,
        level,
        effects,
        surface: kind,
    };
    let path = a
        .path
        .as_ref()
        .map(|p| CameraPath::load(p).map_err(|e| anyhow::anyhow!("{e}")))
        .transpose()?;
    let frames = a
        .frames
        .unwrap_or_else(|| path.as_ref().map_or(1, |p| p.frames));
    let mut source: Box<dyn FrameSource> = match path {
        Some(p) => Box::new(
            PathSource::new(p, Some(frames), view, Extent::of(field), fog_distance).map_err(
                |e| {
                    anyhow::anyhow!(
                        "{}: {e}",
                        a.path
                            .as_ref()
                            .map_or(String::new(), |p| p.display().to_string())
                    )
                },
            )?,
        ),
        None => Box::new(FixedSource {
            view,
            frames: u64::from(frames),
        }),
    };
    let threads = match (a.threads, params.threads) {
        (Some(n), _) => usize::from(n),
        (None, 0) => hc_jobs::available_threads(),
        (None, n) => n,
    };
    let mut caster = TileCaster::new(field, pack.mipmap(), params.clone(), threads)
        .context("cannot start the casting threads")?;
    if let Some(t) = texture {
        caster = caster.with_texture(t);
    }
    if let Some(m) = shadow_mask {
        caster = caster.with_shadow_mask(m);
    }
    let mut cpu = CpuDistanceStage::new(
        pack.pyramid(),
        field.cell() as f32,
        hdr.h_min,
        params.margin_scale,
    )
    .with_threads(usize::from(a.distance_threads))
    .context("cannot start the distance threads")?;
    let mut exact;
    let mut vulkan = None;
    let mut device_name = "none".to_string();
    if method.needs_distance() && method != Method::Oracle && a.distance != DistanceArg::Cpu {
        let opts = hc_gpu::GpuOptions {
            device: a.device.clone(),
            ..hc_gpu::GpuOptions::from_env()
        };
        let opened = hc_gpu::Gpu::new(&opts).and_then(|gpu| {
            device_name = format!("{} ({}, {})", gpu.name(), gpu.kind().name(), gpu.driver());
            hc_gpu::VulkanDistance::new(
                std::sync::Arc::new(gpu),
                pack.pyramid(),
                field.cell(),
                hdr.h_min,
                hc_gpu::DepthMode::ReverseZ {
                    near: 1e-3 * field.cell(),
                },
                f64::from(params.margin_scale),
            )
        });
        match (opened, a.distance) {
            (Ok(mut module), _) => {
                if a.gpu_variant == "single-pass" {
                    module.set_variant(hc_gpu::Variant::SinglePass);
                }
                vulkan = Some(hc_pipeline::VulkanStage { module });
            }
            (Err(e), DistanceArg::Vulkan) => bail!("--distance vulkan: {e}"),
            (Err(e), _) => {
                device_name = "none".into();
                eprintln!("heightcast: notice: {e}; using the cpu distance source");
            }
        }
    }
    let distance: &mut dyn DistanceStage = match (&mut vulkan, method) {
        (_, Method::Oracle) => {
            exact = ExactDistance::new(field, pack.mipmap(), pack.pyramid(), params.clone());
            &mut exact
        }
        (Some(v), _) => v,
        (None, _) => &mut cpu,
    };
    let distance_name = if method.needs_distance() {
        distance.name()
    } else {
        "none"
    };
    // Sinks: the PNG sequence, nothing, or the last frame kept for -o / --dist-out.
    let mut capture = Capture::default();
    let mut sequence = a
        .out_dir
        .as_ref()
        .map(|d| PngSequence::new(d, ss).map_err(|e| anyhow::anyhow!("{e}")))
        .transpose()?;
    let mut null = NullSink;
    let sink: &mut dyn Sink = match (&mut sequence, a.sink.is_some()) {
        (Some(s), _) => s,
        (None, true) => &mut null,
        (None, false) => &mut capture,
    };
    let mut recorder = Recorder::default();
    let mut jsonl = a
        .stats_jsonl
        .as_ref()
        .map(|p| StatsFile::create(p))
        .transpose()?;
    let mut observers: Vec<&mut dyn Observer> = vec![&mut recorder];
    if let Some(j) = jsonl.as_mut().and_then(|j| j.lines.as_mut()) {
        observers.push(j);
    }
    let stages = Stages {
        source: source.as_mut(),
        distance,
        cast: &mut caster,
        sink,
        observers: &mut observers,
    };
    let summary = if a.sequential {
        run_sequential(stages)
    } else {
        run_pipelined(
            &PipelineConfig {
                workspaces: a.workspaces,
            },
            stages,
        )
    }
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    if let Some(j) = jsonl {
        j.finish()?;
    }
    let t_write = Instant::now();
    let (ow, oh) = a.size;
    if let (Some(out), Some(_)) = (&a.output, capture.frame) {
        let rgba = if ss > 1 {
            let mut v = Vec::new();
            hc_pipeline::downsample_into(&capture.rgba, w, ss, &mut v);
            v
        } else {
            std::mem::take(&mut capture.rgba)
        };
        write_png(out, ow, oh, &rgba)
            .with_context(|| format!("{}: cannot write", out.display()))?;
    }
    let t_write = t_write.elapsed().as_secs_f64() * 1e3;
    if let Some(p) = &a.dist_out {
        if capture.frame.is_none() {
            bail!("--dist-out needs the last frame: use -o, not --out-dir or --sink null");
        }
        let bytes: Vec<u8> = capture.t_hit.iter().flat_map(|v| v.to_le_bytes()).collect();
        hc_field::write_atomically(p, |f| std::io::Write::write_all(f, &bytes))
            .with_context(|| format!("{}: cannot write", p.display()))?;
    }
    let resident = field.grid().storage_bytes()
        + pack.mipmap().bytes()
        + if method.needs_distance() {
            pack.pyramid().bytes()
        } else {
            0
        };
    let last = recorder.last;
    let cells_per_ray = if last.rays > 0 {
        last.work.cells as f64 / last.rays as f64
    } else {
        0.0
    };
    if let Some(p) = &a.stats_json {
        let json = serde_json::json!({
            "method": method.name(),
            "size": [ow, oh],
            "supersample": ss,
            "effects": effect_names,
            "frames": summary.frames,
            "threads": threads,
            "distance_threads": a.distance_threads,
            "pipelined": !a.sequential,
            "workspaces": a.workspaces,
            "distance_source": distance_name,
            "device": device_name,
            "gpu_last_frame": vulkan.as_ref().map(|v| serde_json::json!({
                "triangles": v.module.last.triangles,
                "submit_to_fence_ms": v.module.last.gpu_ms,
                "readback_ms": v.module.last.readback_ms,
            })),
            "level": level,
            "profile": params.name,
            "fps": summary.fps(),
            "stages": {
                "distance": summary_of(&mut recorder.distance),
                "cast": summary_of(&mut recorder.cast),
                "display": summary_of(&mut recorder.display),
                "interval": summary_of(&mut recorder.interval),
                "total": summary_of(&mut recorder.latency),
                "write_png": t_write,
            },
            "bound_frames": {
                "distance": summary.bound[0],
                "cast": summary.bound[1],
                "display": summary.bound[2],
            },
            "cast_idle_ms": summary.cast_idle_ns as f64 * 1e-6,
            "gpu_thread_idle_ms": summary.gpu_thread_idle_ns as f64 * 1e-6,
            "hit_pixels": last.hits,
            "cells_per_ray": cells_per_ray,
            "resident_bytes": resident,
        });
        let text = serde_json::to_string_pretty(&json)? + "\n";
        hc_field::write_atomically(p, |f| std::io::Write::write_all(f, text.as_bytes()))
            .with_context(|| format!("{}: cannot write", p.display()))?;
    }
    let med = |v: &mut Vec<f64>| summary_of(v)["median"].as_f64().unwrap_or(0.0);
    let where_to = match (&a.output, &a.out_dir) {
        (_, Some(d)) => format!("{} frames into {}", summary.frames, d.display()),
        (Some(o), None) => o.display().to_string(),
        (None, None) => format!("{} frames (null sink)", summary.frames),
    };
    println!(
        "rendered {where_to} {ow}x{oh}{} with {} (level {level}, {threads} threads, {}): {:.2} frames/s; median ms: distance {:.1}, cast {:.1}, display {:.1}; {} hit rays, {cells_per_ray:.1} cells/ray in the last frame",
        if ss > 1 {
            format!(" ({ss}x{ss} rays a pixel)")
        } else {
            String::new()
        },
        method.name(),
        if a.sequential {
            "sequential".to_string()
        } else {
            format!("pipelined over {} workspaces", a.workspaces)
        },
        summary.fps(),
        med(&mut recorder.distance),
        med(&mut recorder.cast),
        med(&mut recorder.display),
        last.hits,
    );
    Ok(())
}

/// Per-frame stage times kept for the summary (allocation per frame is fine here: it is the
/// command's own bookkeeping, outside the pipeline's steady state only by amortised growth).
#[derive(Default)]
struct Recorder {
    distance: Vec<f64>,
    cast: Vec<f64>,
    display: Vec<f64>,
    interval: Vec<f64>,
    /// Distance start to display end, per frame.
    latency: Vec<f64>,
    last: hc_cast::TileStats,
}

impl Observer for Recorder {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        self.distance.push(st.timings.distance.ms());
        self.cast.push(st.timings.cast.ms());
        self.display.push(st.timings.display.ms());
        self.interval.push(st.interval_ns as f64 * 1e-6);
        let t = st.timings;
        self.latency
            .push(t.display.end_ns.saturating_sub(t.distance.start_ns) as f64 * 1e-6);
        let mut t = hc_cast::TileStats::default();
        for tb in st.tiles {
            t.rays += tb.stats.rays;
            t.hits += tb.stats.hits;
            t.work.cells += tb.stats.work.cells;
        }
        self.last = t;
        Ok(())
    }
}

/// The `--stats-jsonl` file: written beside its final name and renamed when the run succeeds,
/// so a failed run leaves no partial statistics in place of good ones.
struct StatsFile {
    path: PathBuf,
    tmp: PathBuf,
    lines: Option<JsonLines<std::io::BufWriter<std::fs::File>>>,
}

impl StatsFile {
    fn create(path: &std::path::Path) -> Result<Self> {
        let mut name = path.file_name().unwrap_or_default().to_os_string();
        name.push(".partial");
        let tmp = path.with_file_name(name);
        let f = std::fs::File::create(&tmp)
            .with_context(|| format!("{}: cannot write", path.display()))?;
        Ok(StatsFile {
            path: path.to_path_buf(),
            tmp,
            lines: Some(JsonLines::new(std::io::BufWriter::with_capacity(
                1 << 20,
                f,
            ))),
        })
    }

    fn finish(mut self) -> Result<()> {
        let (path, tmp) = (self.path.clone(), self.tmp.clone());
        let Some(lines) = self.lines.take() else {
            return Ok(());
        };
        let done = lines
            .finish()
            .and_then(|w| w.into_inner().map_err(std::io::IntoInnerError::into_error))
            .and_then(|f| f.sync_all())
            .and_then(|()| std::fs::rename(&tmp, &path));
        if let Err(e) = done {
            let _ = std::fs::remove_file(&tmp);
            bail!("{}: cannot write: {e}", path.display());
        }
        Ok(())
    }
}

impl Drop for StatsFile {
    fn drop(&mut self) {
        // Still holding the writer: the run failed before `finish`; leave nothing behind.
        if self.lines.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

use hc_pipeline::write_png;
