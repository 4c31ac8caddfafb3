//! `heightcast render`: headless rendering of a pack to a PNG.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use hc_field::AtomicFile;
use hc_pipeline::{
    CameraPath, Capture, FrameSource, JsonLines, NullSink, Observer, PngSequence, Sink, Summary,
    median,
};
use hc_session::{GpuAccess, Recorder, RunMode, Session, SessionArgs, variant_name};

/// `--sink`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum SinkArg {
    /// Discard every frame (benchmarks).
    Null,
}

#[derive(Args)]
pub(crate) struct RenderArgs {
    #[command(flatten)]
    session: SessionArgs,
    /// Output PNG (the last frame); not needed with --out-dir or --sink null.
    #[arg(short, long, required_unless_present_any = ["out_dir", "sink"])]
    output: Option<PathBuf>,
    /// Write every frame as DIR/frame_NNNNN.png (the PNG-sequence sink).
    #[arg(long, conflicts_with = "sink")]
    out_dir: Option<PathBuf>,
    /// The display stage's sink: `null` discards frames (benchmarks).
    #[arg(long, value_enum)]
    sink: Option<SinkArg>,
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
    /// Render this many frames (timings are over all of them); default 1, or the path's count.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    frames: Option<u32>,
    /// Write the hit distance per pixel (raw little-endian f32, row 0 at the top, -1 for a miss).
    #[arg(long)]
    dist_out: Option<PathBuf>,
    /// Write timings and statistics as one JSON object.
    #[arg(long)]
    stats_json: Option<PathBuf>,
    /// Drop the pack from the page cache before opening it: the open and the first frames
    /// read it from the disk (cold-cache measurements).
    #[arg(long)]
    cold: bool,
}

pub(crate) fn run(a: &RenderArgs) -> Result<()> {
    for out in [
        a.output.as_ref(),
        a.dist_out.as_ref(),
        a.stats_json.as_ref(),
        a.stats_jsonl.as_ref(),
    ]
    .into_iter()
    .flatten()
    {
        crate::check_out_dir(out, "")?;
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
    let cfg = a.session.config()?;
    if a.cold {
        hc_field::pack::evict_file(&cfg.pack)?;
    }
    let t_open = Instant::now();
    let pack = hc_field::Pack::open(&cfg.pack)?;
    let open_ms = t_open.elapsed().as_secs_f64() * 1e3;
    let mut session = Session::new(&cfg, &pack, GpuAccess::Open)?;
    let path = a.path.as_ref().map(|p| CameraPath::load(p)).transpose()?;
    let frames = a
        .frames
        .unwrap_or_else(|| path.as_ref().map_or(1, |p| p.frames));
    let mut source: Box<dyn FrameSource> = match &path {
        Some(p) => Box::new(session.path_source(p, Some(frames))?),
        None => Box::new(session.fixed_source(u64::from(frames))),
    };
    // Said once the input has been read: a bad path is its one error line, nothing before it.
    for n in session.notices() {
        eprintln!("heightcast: notice: {n}");
    }
    let method = cfg.method;
    let ss = cfg.supersample;
    let (w, _) = cfg.buffer_size();
    // Sinks: the PNG sequence, nothing, or the last frame kept for -o / --dist-out.
    let mut capture = Capture::default();
    let mut sequence = a
        .out_dir
        .as_ref()
        .map(|d| PngSequence::new(d, ss))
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
    let mode = if a.sequential {
        RunMode::Sequential
    } else {
        RunMode::Pipelined {
            workspaces: a.workspaces,
        }
    };
    let summary = {
        let mut observers: Vec<&mut dyn Observer> = vec![&mut recorder];
        if let Some(j) = jsonl.as_mut() {
            observers.push(&mut j.lines);
        }
        session.run(source.as_mut(), sink, &mut observers, mode)?
    };
    if let Some(n) = session.underground().notice() {
        eprintln!("heightcast: notice: {n}");
    }
    if let Some(j) = jsonl {
        j.finish()?;
    }
    let t_write = Instant::now();
    let (ow, oh) = cfg.size;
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
    let level = session.view().level;
    let bound = session.view().bound_sel();
    let volume = session.volume_summary();
    let threads = session.threads();
    let cells_per_ray = recorder.cells_per_ray();
    if let Some(p) = &a.stats_json {
        let effect_names: Vec<&str> = session.view().effects.list().map(|e| e.name()).collect();
        let json = serde_json::json!({
            "method": method.name(),
            "size": [ow, oh],
            "supersample": ss,
            "effects": effect_names,
            "frames": summary.frames,
            "threads": threads,
            "distance_threads": cfg.distance_threads,
            "pipelined": !a.sequential,
            "workspaces": a.workspaces,
            "distance_source": session.distance_name(method),
            "gpu_variant": variant_name(cfg.gpu.variant),
            // What cast the primary rays (the packets run some methods only).
            "kernel": if method.has_packets() { cfg.kernel.resolve().name() } else { "scalar" },
            "device": session.device().unwrap_or("none"),
            "gpu_last_frame": session.gpu_module().filter(|_| session.distance_name(method) == "vulkan").map(|m| serde_json::json!({
                "triangles": m.last.triangles,
                "submit_to_fence_ms": m.last.gpu_ms,
                "readback_ms": m.last.readback_ms,
                // Where the two-pass variant's pass 2 ran (none for the single pass).
                "pass2": (cfg.gpu.variant == hc_gpu::Variant::TwoPass)
                    .then(|| if m.pass2_on_host() { "host" } else { "device" }),
            })),
            "level": level,
            "volume": bound.kind.name(),
            // `--level auto`: the rung now, the moves, the frames each rung got.
            // `--distance auto` too: the source now and its switches.
            "auto": session.auto().filter(|_| session.view().auto).map(|a| serde_json::json!({
                "now": a.ladder().current().describe(),
                "source": a.source().map_or(session.distance_name(method), |s| s.name()),
                "moves": a.moves(),
                "switches": a.switches.len(),
                "frames": a.rung_frames(),
            })),
            // The frames each distance source served.
            "distance_sources": recorder.source_counts(),
            "profile": session.params().name,
            "fps": summary.fps(),
            "stages": {
                "distance": Summary::of(&recorder.distance),
                "cast": Summary::of(&recorder.cast),
                "display": Summary::of(&recorder.display),
                // The `tiles` source's rasterization inside the cast stage (CPU ms over jobs).
                "tile_starts": Summary::of(&recorder.tile_starts),
                "interval": Summary::of(&recorder.interval),
                "total": Summary::of(&recorder.latency),
                "write_png": t_write,
            },
            "bound_frames": {
                "distance": summary.bound[0],
                "cast": summary.bound[1],
                "display": summary.bound[2],
            },
            "cast_idle_ms": summary.cast_idle_ns as f64 * 1e-6,
            "gpu_thread_idle_ms": summary.gpu_thread_idle_ns as f64 * 1e-6,
            "hit_pixels": recorder.hits,
            "cells_per_ray": cells_per_ray,
            // The last frame's objects (zeros without objects): pixels they won, and the BVH
            // nodes and triangles the frame's primary rays and its shadow rays cost.
            "objects": {
                "hit_pixels": recorder.object_hits,
                "bvh_nodes": recorder.object_work.nodes,
                "triangle_tests": recorder.object_work.tests,
                "shadow_bvh_nodes": recorder.object_shadow_work.nodes,
                "shadow_triangle_tests": recorder.object_shadow_work.tests,
            },
            "resident_bytes": session.resident_bytes(method),
            "open_ms": open_ms,
            "cold": a.cold,
            "prefetch": cfg.prefetch,
            // Per frame with --resident: the pack's bytes in memory after its distance stage.
            "pack_resident": recorder.resident,
            "prefetch_pages_ms": recorder.prefetch,
            "frame_ms": recorder.interval,
        });
        let text = serde_json::to_string_pretty(&json)? + "\n";
        hc_field::write_atomically(p, |f| std::io::Write::write_all(f, text.as_bytes()))
            .with_context(|| format!("{}: cannot write", p.display()))?;
    }
    let where_to = match (&a.output, &a.out_dir) {
        (_, Some(d)) => format!("{} frames into {}", summary.frames, d.display()),
        (Some(o), None) => o.display().to_string(),
        (None, None) => format!("{} frames (null sink)", summary.frames),
    };
    println!(
        "rendered {where_to} {ow}x{oh}{} with {} ({volume}, {threads} threads, {}): {:.2} frames/s; median ms: distance {:.1}, cast {:.1}, display {:.1}; {} hit rays, {cells_per_ray:.1} cells/ray in the last frame",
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
        median(&recorder.distance),
        median(&recorder.cast),
        median(&recorder.display),
        recorder.hits,
    );
    if let (Some(first), Some(last)) = (recorder.resident.first(), recorder.resident.last()) {
        println!(
            "pack     {} of {} resident after the first frame's distance stage, {} after the last; opened in {open_ms:.0} ms{}",
            hc_bench::mem::bytes(*first),
            hc_bench::mem::bytes(pack.file_len()),
            hc_bench::mem::bytes(*last),
            if a.cold { " (cold)" } else { "" }
        );
    }
    if !recorder.prefetch.is_empty() {
        let pages: u64 = recorder.prefetch.iter().map(|p| p.0).sum();
        let ms: Vec<f64> = recorder.prefetch.iter().map(|p| p.1).collect();
        println!(
            "prefetch {pages} pages asked over {} frames, median {:.1} ms a frame",
            ms.len(),
            median(&ms)
        );
    }
    if recorder.object_hits + recorder.object_work.nodes + recorder.object_shadow_work.nodes > 0 {
        let rays = recorder.rays.max(1) as f64;
        println!(
            "objects in the last frame: {} pixels; a primary ray {:.1} BVH nodes and {:.2} triangle tests, shadow rays {:.1} nodes a primary ray",
            recorder.object_hits,
            recorder.object_work.nodes as f64 / rays,
            recorder.object_work.tests as f64 / rays,
            recorder.object_shadow_work.nodes as f64 / rays,
        );
    }
    Ok(())
}

/// The `--stats-jsonl` file, on the one atomic writer (`hc_field::AtomicFile`): renamed into
/// place when the run succeeds, removed when it fails, so a failed run leaves no partial
/// statistics in place of good ones.
struct StatsFile {
    path: PathBuf,
    out: AtomicFile,
    lines: JsonLines<BufWriter<File>>,
}

impl StatsFile {
    fn create(path: &std::path::Path) -> Result<Self> {
        let cannot = || format!("{}: cannot write", path.display());
        let out = AtomicFile::create(path).with_context(cannot)?;
        let file = out.file().try_clone().with_context(cannot)?;
        Ok(StatsFile {
            path: path.to_path_buf(),
            out,
            lines: JsonLines::new(BufWriter::with_capacity(1 << 20, file)),
        })
    }

    fn finish(self) -> Result<()> {
        let StatsFile { path, out, lines } = self;
        lines
            .finish()
            .and_then(|w| w.into_inner().map_err(std::io::IntoInnerError::into_error))
            .and_then(|f| {
                drop(f);
                out.commit()
            })
            .with_context(|| format!("{}: cannot write", path.display()))
    }
}

use hc_pipeline::write_png;
