//! `heightcast render`: headless rendering of a pack to a PNG.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use hc_field::AtomicFile;
use hc_pipeline::{
    CameraPath, Capture, FrameSource, JsonLines, NullSink, Observer, PngSequence, RunSummary, Sink,
    Summary, median,
};
use hc_session::{GpuAccess, Recorder, RenderConfig, RunMode, Session, SessionArgs, variant_name};
use serde::Serialize;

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
    check_outputs(a)?;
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
    // Sinks: the PNG sequence, nothing, or the last frame kept for -o / --dist-out.
    let mut capture = Capture::default();
    let mut sequence = a
        .out_dir
        .as_ref()
        .map(|d| PngSequence::new(d, cfg.supersample))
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
    let write_png_ms = write_outputs(a, &cfg, &mut capture)?;
    let run = Run {
        a,
        cfg: &cfg,
        session: &session,
        recorder: &recorder,
        summary: &summary,
        open_ms,
    };
    if let Some(p) = &a.stats_json {
        let text = serde_json::to_string_pretty(&RenderStats::of(&run, write_png_ms))? + "\n";
        hc_field::write_atomically(p, |f| std::io::Write::write_all(f, text.as_bytes()))
            .with_context(|| format!("{}: cannot write", p.display()))?;
    }
    run.print(&pack);
    Ok(())
}

/// Refuses output paths whose folders do not exist, and settings that cannot run, before any
/// work is done.
fn check_outputs(a: &RenderArgs) -> Result<()> {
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
    Ok(())
}

/// Writes the last frame's image (`-o`) and distances (`--dist-out`); the image's write time
/// in ms.
fn write_outputs(a: &RenderArgs, cfg: &RenderConfig, capture: &mut Capture) -> Result<f64> {
    let t_write = Instant::now();
    let (ss, (w, _), (ow, oh)) = (cfg.supersample, cfg.buffer_size(), cfg.size);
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
    Ok(t_write)
}

/// A finished run, for its statistics file and its summary lines.
struct Run<'r, 'p> {
    a: &'r RenderArgs,
    cfg: &'r RenderConfig,
    session: &'r Session<'p>,
    recorder: &'r Recorder,
    summary: &'r RunSummary,
    open_ms: f64,
}

impl Run<'_, '_> {
    /// The lines `render` prints at the end.
    fn print(&self, pack: &hc_field::Pack) {
        let (a, cfg, recorder, summary) = (self.a, self.cfg, self.recorder, self.summary);
        let (ss, (ow, oh), method) = (cfg.supersample, cfg.size, cfg.method);
        let where_to = match (&a.output, &a.out_dir) {
            (_, Some(d)) => format!("{} frames into {}", summary.frames, d.display()),
            (Some(o), None) => o.display().to_string(),
            (None, None) => format!("{} frames (null sink)", summary.frames),
        };
        println!(
            "rendered {where_to} {ow}x{oh}{} with {} ({}, {} threads, {}): {:.2} frames/s; median ms: distance {:.1}, cast {:.1}, display {:.1}; {} hit rays, {:.1} cells/ray in the last frame",
            if ss > 1 {
                format!(" ({ss}x{ss} rays a pixel)")
            } else {
                String::new()
            },
            method.name(),
            self.session.volume_summary(),
            self.session.threads(),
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
            recorder.cells_per_ray(),
        );
        if let (Some(first), Some(last)) = (recorder.resident.first(), recorder.resident.last()) {
            println!(
                "pack     {} of {} resident after the first frame's distance stage, {} after the last; opened in {:.0} ms{}",
                hc_bench::mem::bytes(*first),
                hc_bench::mem::bytes(pack.file_len()),
                hc_bench::mem::bytes(*last),
                self.open_ms,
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
        if recorder.object_hits + recorder.object_work.nodes + recorder.object_shadow_work.nodes > 0
        {
            let rays = recorder.rays.max(1) as f64;
            println!(
                "objects in the last frame: {} pixels; a primary ray {:.1} BVH nodes and {:.2} triangle tests, shadow rays {:.1} nodes a primary ray",
                recorder.object_hits,
                recorder.object_work.nodes as f64 / rays,
                recorder.object_work.tests as f64 / rays,
                recorder.object_shadow_work.nodes as f64 / rays,
            );
        }
    }
}

/// `--stats-json`: the run's statistics, one object (fields in this order).
#[derive(Serialize)]
struct RenderStats {
    method: &'static str,
    size: [u32; 2],
    supersample: u32,
    effects: Vec<&'static str>,
    frames: u64,
    threads: usize,
    distance_threads: usize,
    pipelined: bool,
    workspaces: usize,
    distance_source: &'static str,
    gpu_variant: &'static str,
    /// What cast the primary rays (the packets run some methods only).
    kernel: &'static str,
    device: String,
    gpu_last_frame: Option<GpuLastFrame>,
    level: usize,
    volume: &'static str,
    /// `--level auto`: the rung now, the moves, the frames each rung got; `--distance auto`
    /// too: the source now and its switches.
    auto: Option<AutoStats>,
    /// The frames each distance source served.
    distance_sources: BTreeMap<&'static str, u64>,
    profile: String,
    fps: f64,
    stages: Stages,
    bound_frames: BoundFrames,
    cast_idle_ms: f64,
    gpu_thread_idle_ms: f64,
    hit_pixels: u64,
    cells_per_ray: f64,
    /// The last frame's objects (zeros without objects).
    objects: ObjectStats,
    resident_bytes: u64,
    open_ms: f64,
    cold: bool,
    prefetch: bool,
    /// Per frame with --resident: the pack's bytes in memory after its distance stage.
    pack_resident: Vec<u64>,
    prefetch_pages_ms: Vec<(u64, f64)>,
    frame_ms: Vec<f64>,
}

/// The GPU module's last frame.
#[derive(Serialize)]
struct GpuLastFrame {
    triangles: usize,
    submit_to_fence_ms: f64,
    readback_ms: f64,
    /// Where the two-pass variant's pass 2 ran (none for the single pass).
    pass2: Option<&'static str>,
}

/// `--level auto`'s and `--distance auto`'s end state.
#[derive(Serialize)]
struct AutoStats {
    now: String,
    source: &'static str,
    moves: usize,
    switches: usize,
    frames: BTreeMap<String, u64>,
}

/// Each stage's times over the frames (ms).
#[derive(Serialize)]
struct Stages {
    distance: Summary,
    cast: Summary,
    display: Summary,
    /// The `tiles` source's rasterization inside the cast stage (CPU ms over jobs).
    tile_starts: Summary,
    interval: Summary,
    total: Summary,
    write_png: f64,
}

/// How many frames each stage bounded.
#[derive(Serialize)]
struct BoundFrames {
    distance: u64,
    cast: u64,
    display: u64,
}

/// Pixels the objects won, and the BVH nodes and triangles the frame's primary rays and its
/// shadow rays cost.
#[derive(Serialize)]
struct ObjectStats {
    hit_pixels: u64,
    bvh_nodes: u64,
    triangle_tests: u64,
    shadow_bvh_nodes: u64,
    shadow_triangle_tests: u64,
}

impl RenderStats {
    fn of(run: &Run<'_, '_>, write_png_ms: f64) -> RenderStats {
        let (a, cfg, session, recorder, summary) =
            (run.a, run.cfg, run.session, run.recorder, run.summary);
        let method = cfg.method;
        let view = session.view();
        RenderStats {
            method: method.name(),
            size: [cfg.size.0, cfg.size.1],
            supersample: cfg.supersample,
            effects: view.effects.list().map(|e| e.name()).collect(),
            frames: summary.frames,
            threads: session.threads(),
            distance_threads: cfg.distance_threads,
            pipelined: !a.sequential,
            workspaces: a.workspaces,
            distance_source: session.distance_name(method),
            gpu_variant: variant_name(cfg.gpu.variant),
            kernel: if method.has_packets() {
                cfg.kernel.resolve().name()
            } else {
                "scalar"
            },
            device: session.device().unwrap_or("none").to_string(),
            gpu_last_frame: session
                .gpu_module()
                .filter(|_| session.distance_name(method) == "vulkan")
                .map(|m| GpuLastFrame {
                    triangles: m.last.triangles,
                    submit_to_fence_ms: m.last.gpu_ms,
                    readback_ms: m.last.readback_ms,
                    pass2: (cfg.gpu.variant == hc_gpu::Variant::TwoPass)
                        .then(|| if m.pass2_on_host() { "host" } else { "device" }),
                }),
            level: view.level,
            volume: view.bound_sel().kind.name(),
            auto: session.auto().filter(|_| view.auto).map(|c| AutoStats {
                now: c.ladder().current().describe(),
                source: c
                    .source()
                    .map_or(session.distance_name(method), |s| s.name()),
                moves: c.moves(),
                switches: c.switches.len(),
                frames: c.rung_frames(),
            }),
            distance_sources: recorder.source_counts(),
            profile: session.params().name.clone(),
            fps: summary.fps(),
            stages: Stages {
                distance: Summary::of(&recorder.distance),
                cast: Summary::of(&recorder.cast),
                display: Summary::of(&recorder.display),
                tile_starts: Summary::of(&recorder.tile_starts),
                interval: Summary::of(&recorder.interval),
                total: Summary::of(&recorder.latency),
                write_png: write_png_ms,
            },
            bound_frames: BoundFrames {
                distance: summary.bound[0],
                cast: summary.bound[1],
                display: summary.bound[2],
            },
            cast_idle_ms: summary.cast_idle_ns as f64 * 1e-6,
            gpu_thread_idle_ms: summary.gpu_thread_idle_ns as f64 * 1e-6,
            hit_pixels: recorder.hits,
            cells_per_ray: recorder.cells_per_ray(),
            objects: ObjectStats {
                hit_pixels: recorder.object_hits,
                bvh_nodes: recorder.object_work.nodes,
                triangle_tests: recorder.object_work.tests,
                shadow_bvh_nodes: recorder.object_shadow_work.nodes,
                shadow_triangle_tests: recorder.object_shadow_work.tests,
            },
            resident_bytes: session.resident_bytes(method),
            open_ms: run.open_ms,
            cold: a.cold,
            prefetch: cfg.prefetch,
            pack_resident: recorder.resident.clone(),
            prefetch_pages_ms: recorder.prefetch.clone(),
            frame_ms: recorder.interval.clone(),
        }
    }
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
