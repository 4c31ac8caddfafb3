//! `heightcast render`: headless rendering of a pack to a PNG.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use glam::DVec3;
use hc_cast::{
    AnyField, BoundLevel, Camera, CpuDistance, DistanceBuffer, DistanceSource, Frame, Method,
    RenderParams, Shading, SurfaceKind, with_field,
};
use hc_field::Pack;
use rayon::prelude::{
    IndexedParallelIterator, IntoParallelRefIterator, IntoParallelRefMutIterator, ParallelIterator,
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
    /// Output PNG.
    #[arg(short, long)]
    output: PathBuf,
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
    #[arg(long, value_enum, default_value_t = DistanceArg::Cpu)]
    distance: DistanceArg,
    /// Render profile: a preset (exact, balanced, fast) or a TOML file like profiles/*.toml.
    #[arg(long, default_value = "exact")]
    profile: String,
    /// Pyramid level of the bounding volume (overrides the profile).
    #[arg(long)]
    level: Option<usize>,
    /// Surface between samples.
    #[arg(long, value_enum, default_value_t = Surface::Bilinear)]
    surface: Surface,
    /// Render this many frames (timings are over all of them).
    #[arg(long, default_value_t = 1)]
    frames: u32,
    /// Tile size in pixels (overrides the profile).
    #[arg(long)]
    tile: Option<u32>,
    /// Casting threads (default: one per core).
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

fn parse_size(s: &str) -> Result<(u32, u32), String> {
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
fn summary(v: &mut [f64]) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let med = if v.is_empty() { 0.0 } else { v[v.len() / 2] };
    serde_json::json!({ "min": v.first().copied().unwrap_or(0.0), "median": med, "max": v.last().copied().unwrap_or(0.0) })
}

pub(crate) fn run(a: &RenderArgs) -> Result<()> {
    let method =
        Method::from_name(&a.method).with_context(|| format!("unknown --method '{}'", a.method))?;
    if let Some(dir) = a.output.parent().filter(|p| !p.as_os_str().is_empty())
        && !dir.is_dir()
    {
        bail!(
            "{}: cannot write: output directory does not exist",
            a.output.display()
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
    let mut source = if method.needs_distance() {
        Some(CpuDistance {
            margin_scale: params.margin_scale,
            bound: BoundLevel::new(pack.pyramid(), level, field.cell() as f32, hdr.h_min)
                .with_context(|| {
                    format!(
                        "{}: no pyramid level {level} (the pack has {})",
                        pack_path.display(),
                        pack.pyramid().len()
                    )
                })?,
        })
    } else {
        None
    };
    let any = AnyField::new(field, pack.mipmap());
    let drape = texture.map(|t| hc_cast::Drape {
        texture: t,
        extent: [
            (field.width().max(2) - 1) as f32,
            (field.depth().max(2) - 1) as f32,
        ],
        pixel_angle: (2.0 * (cam.fov_y * 0.5).tan() / f64::from(h)) as f32,
        cell: field.cell() as f32,
        mip_bias: params.mip_bias,
    });
    let mut shading = Shading::for_range(hdr.h_min, hdr.h_max);
    if let Some(m) = shadow_mask {
        // Baked shadows hold for the sun they were baked for: shade with that sun.
        shading.sun = glam::Vec3::from(m.sun().dir());
    }
    let kind = match a.surface {
        Surface::Bilinear => SurfaceKind::Bilinear,
        Surface::Triangles => SurfaceKind::Triangles,
    };
    let surface = params.recon(kind, cam.fov_y, h, field.cell() as f32);
    let n = w as usize * h as usize;
    let mut rgba = vec![0u8; 4 * n];
    let mut t_hit = vec![-1.0f32; n];
    let mut dist = DistanceBuffer::new(w, h);
    let (mut t_dist, mut t_cast, mut t_total) = (Vec::new(), Vec::new(), Vec::new());
    let (mut rays, mut hits, mut cells) = (0u64, 0u64, 0u64);
    let tile_list = hc_cast::tiles_for(method, w, h, params.tile);
    if method == Method::Oracle {
        // The exact hits, from an untimed hybrid pass, become the distance buffer: each ray
        // starts just before its hit (the margin of the cpu source), misses are bypassed.
        if let Some(src) = source.as_mut() {
            src.fill(&cam, &mut dist)
                .map_err(|e| anyhow::anyhow!("distance source {}: {e}", src.name()))?;
        }
        with_field!(&any, f => {
            let frame = Frame { field: f, cam: &cam, method: Method::Hybrid, surface, dist: Some(&dist), shading, rays: cam.rays(), effects, drape: None, shadow_mask: None };
            for tile in &tile_list {
                frame.render_tile(*tile, &mut rgba, &mut t_hit);
            }
        });
        let cell = field.cell() as f32;
        for (d, &t) in dist.t.iter_mut().zip(&t_hit) {
            *d = if t < 0.0 {
                hc_cast::BYPASS
            } else {
                (t - hc_cast::distance::margin(t, cell)).max(0.0)
            };
        }
    }
    let threads = a.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, usize::from),
        usize::from,
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("cast-{i}"))
        .build()
        .context("cannot start the casting threads")?;
    let mut tile_bufs: Vec<(Vec<u8>, Vec<f32>)> = tile_list
        .iter()
        .map(|t| {
            (
                vec![0u8; 4 * (t.w * t.h) as usize],
                vec![0f32; (t.w * t.h) as usize],
            )
        })
        .collect();
    for _ in 0..a.frames.max(1) {
        let t0 = Instant::now();
        if let (Some(src), false) = (source.as_mut(), method == Method::Oracle) {
            src.fill(&cam, &mut dist)
                .map_err(|e| anyhow::anyhow!("distance source {}: {e}", src.name()))?;
        }
        let t1 = Instant::now();
        let (r, hh, c) = with_field!(&any, f => {
            let frame = Frame { field: f, cam: &cam, method, surface, dist: source.as_ref().map(|_| &dist), shading, rays: cam.rays(), effects, drape: drape.as_ref().map(|d| hc_cast::Drape { ..*d }), shadow_mask };
            // Each tile renders into its own buffer (allocated once, before the first frame)
            // on the casting pool, then is copied into the frame.
            let acc = pool.install(|| {
                tile_bufs
                    .par_iter_mut()
                    .zip(tile_list.par_iter())
                    .map(|((tb_rgba, tb_t), tile)| {
                        let s = frame.render_tile_local(*tile, tb_rgba, tb_t);
                        (s.rays, s.hits, s.work.cells)
                    })
                    .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2))
            });
            for ((tb_rgba, tb_t), tile) in tile_bufs.iter().zip(&tile_list) {
                let tw = tile.w as usize;
                for row in 0..tile.h as usize {
                    let i = (tile.y0 as usize + row) * w as usize + tile.x0 as usize;
                    rgba[4 * i..4 * (i + tw)].copy_from_slice(&tb_rgba[4 * row * tw..4 * (row + 1) * tw]);
                    t_hit[i..i + tw].copy_from_slice(&tb_t[row * tw..(row + 1) * tw]);
                }
            }
            acc
        });
        (rays, hits, cells) = (r, hh, c);
        let t2 = Instant::now();
        t_dist.push((t1 - t0).as_secs_f64() * 1e3);
        t_cast.push((t2 - t1).as_secs_f64() * 1e3);
        t_total.push((t2 - t0).as_secs_f64() * 1e3);
    }
    let t = Instant::now();
    let (ow, oh) = a.size;
    let rgba = if ss > 1 {
        downsample(&rgba, w, ss)
    } else {
        rgba
    };
    write_png(&a.output, ow, oh, &rgba)
        .with_context(|| format!("{}: cannot write", a.output.display()))?;
    let t_display = t.elapsed().as_secs_f64() * 1e3;
    if let Some(p) = &a.dist_out {
        let bytes: Vec<u8> = t_hit.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(p, bytes).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    let resident = field.grid().storage_bytes()
        + pack.mipmap().bytes()
        + source.as_ref().map_or(0, |_| pack.pyramid().bytes());
    if let Some(p) = &a.stats_json {
        let json = serde_json::json!({
            "method": method.name(),
            "size": [ow, oh],
            "supersample": ss,
            "effects": effect_names,
            "frames": a.frames.max(1),
            "threads": threads,
            "distance_source": match (method, source.as_ref().map(|s| s.name())) {
                (Method::Oracle, _) => "exact (oracle)",
                (_, Some(name)) => name,
                (_, None) => "none",
            },
            "device": "none",
            "level": level,
            "profile": params.name,
            "stages": {
                "distance": summary(&mut t_dist),
                "cast": summary(&mut t_cast),
                "display": summary(&mut [t_display]),
                "total": summary(&mut t_total),
            },
            "hit_pixels": hits,
            "cells_per_ray": if rays > 0 { cells as f64 / rays as f64 } else { 0.0 },
            "resident_bytes": resident,
        });
        std::fs::write(p, serde_json::to_string_pretty(&json)? + "\n")
            .with_context(|| format!("{}: cannot write", p.display()))?;
    }
    let mut tc = t_cast.clone();
    let med = summary(&mut tc)["median"].as_f64().unwrap_or(0.0);
    println!(
        "rendered {} {ow}x{oh}{} with {} (level {level}): cast {med:.1} ms median over {} frames, {hits} hit rays, {:.1} cells/ray",
        a.output.display(),
        if ss > 1 {
            format!(" ({ss}x{ss} rays a pixel)")
        } else {
            String::new()
        },
        method.name(),
        a.frames.max(1),
        if rays > 0 {
            cells as f64 / rays as f64
        } else {
            0.0
        }
    );
    Ok(())
}

/// Box filter of `n x n` blocks of an RGBA8 image `w` pixels wide, averaged in linear light.
fn downsample(rgba: &[u8], w: u32, n: u32) -> Vec<u8> {
    let to_lin = |c: u8| {
        let c = f32::from(c) / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    let (w, n) = (w as usize, n as usize);
    let h = rgba.len() / 4 / w;
    let (ow, oh) = (w / n, h / n);
    let mut out = vec![255u8; 4 * ow * oh];
    for y in 0..oh {
        for x in 0..ow {
            let mut acc = [0f32; 3];
            for dy in 0..n {
                for dx in 0..n {
                    let i = 4 * ((y * n + dy) * w + x * n + dx);
                    for k in 0..3 {
                        acc[k] += to_lin(rgba[i + k]);
                    }
                }
            }
            for k in 0..3 {
                out[4 * (y * ow + x) + k] = hc_cast::shade::to_srgb8(acc[k] / (n * n) as f32);
            }
        }
    }
    out
}

fn write_png(path: &std::path::Path, w: u32, h: u32, rgba: &[u8]) -> std::io::Result<()> {
    hc_field::write_atomically(path, |out| {
        let mut enc = png::Encoder::new(out, w, h);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(std::io::Error::other)?;
        wr.write_image_data(rgba).map_err(std::io::Error::other)?;
        wr.finish().map_err(std::io::Error::other)
    })
}
