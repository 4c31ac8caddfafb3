//! `heightcast bench`: the one place where the project's performance and accuracy are
//! measured, reproducibly (issue 6). Sections, in the order they run:
//!
//! 1. preprocessing: generated fBm terrains of each size and the bundled real DEMs through
//!    `prep` (import, pyramid, mipmap, pack), with throughput and peak memory; the packs it
//!    writes are the ones every later section renders;
//! 2. methods (paper Figure 12): casting time (sequential) and end-to-end pipelined frames per
//!    second of every traversal method along a camera path, methods interleaved round by round;
//! 3. the GPU module (paper Tables 2 and 3): distance-stage time by bounding level and
//!    triangle count, two-pass vs single-pass vs the `cpu` source, readback, and the level from
//!    which the GPU stage stops being the bottleneck; the depth-precision table (Eq. 1 vs
//!    reverse-Z at far/near 1e3, 1e5, 1e7);
//! 4. accuracy against time: every method and profile variant against `reference`, with the
//!    Pareto front; the mip bias on the same terrain draped with a generated texture;
//! 5. memory: resident bytes per method and size, and the largest field that fits;
//! 6. scenes with objects (issue 14): herds of Spot on the Puget Sound DEM, the BVH from the
//!    proxies' start or the camera, turned or world boxes, by budget, beside the terrain
//!    alone;
//! 7. bounding volumes (issue 15): pyramid levels against conservative TINs of the same
//!    triangle budgets (mean gap from start to hit, cells a ray, cast and distance ms, fps);
//! 8. `--level auto` against fixed budgets (issue 15);
//! 9. whole frames by distance source (issue 30): the default (`--distance auto`), the
//!    `tiles` source, the GPU module, `quadtree` and `oracle`, pipelined, levels auto;
//! 10. scale (issue 16): every generated terrain from its mapped pack, cold and warm, with and
//!     without the prefetch, with its resident bytes. Terrains past 16384^2 (32768^2 by
//!     default) go through `prep` and this section only.
//!
//! Everything lands in `DIR/results.json`, CSV tables, PNG plots and `DIR/report.md`, each
//! section's part as soon as it ends ([`stop`]): a run stopped by a signal keeps every finished
//! section and says which are missing. `--sections` runs only some.

mod accuracy;
mod auto;
mod bounds;
mod frames;
mod gpu;
mod machine;
pub mod mem;
mod memory;
mod methods;
mod plot;
mod prep;
mod report;
mod rig;
mod scale;
mod scene;
mod stop;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use hc_session::DistanceArg;

/// Fields past this many samples are left to the `scale` section (16384^2).
const SECTIONS_MAX_SAMPLES: u64 = 16384 * 16384;

/// `heightcast bench`'s options.
#[derive(Args)]
pub struct BenchArgs {
    /// Sides of the generated fBm terrains, comma-separated (default
    /// 1024,2048,4096,8192,16384,32768; with --quick 512,1024). Sides past 16384 are prepared
    /// and rendered cold and warm (sections `prep`, `scale`), not compared method by method.
    #[arg(long, value_delimiter = ',')]
    sizes: Option<Vec<u32>>,
    /// Image size WIDTHxHEIGHT (default 800x600; with --quick 320x240).
    #[arg(long, value_parser = hc_session::parse_size)]
    size: Option<(u32, u32)>,
    /// Casting threads (default: one per core).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: Option<u16>,
    /// The camera path every method flies.
    #[arg(long, default_value = "configs/paths/flyover.toml")]
    path: PathBuf,
    /// Output directory (created): results.json, CSV tables, PNG plots, report.md.
    #[arg(long, default_value = "out/bench")]
    out: PathBuf,
    /// A small run (under 3 minutes here): small sizes and image, few frames, one round.
    #[arg(long)]
    quick: bool,
    /// Frames per run along the path (default 8; with --quick 3).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    frames: Option<u32>,
    /// Rounds of the interleaved method comparison (default 3; with --quick 1).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    rounds: Option<u32>,
    /// The bundled real DEMs (ps_height_1k.png, half_dome_ned.asc).
    #[arg(long, default_value = "data")]
    data: PathBuf,
    /// Where t_start comes from for raster and hybrid (auto: the GPU module if a device opens).
    #[arg(long, value_enum, default_value_t = DistanceArg::Auto)]
    distance: DistanceArg,
    /// The Vulkan device: one whose name contains this.
    #[arg(long)]
    device: Option<String>,
    /// Keep the packs written under DIR/packs (they are removed at the end otherwise).
    #[arg(long)]
    keep_packs: bool,
    /// Run only these sections, comma-separated (default: all). `prep` runs whenever another
    /// does: it writes the packs they render.
    #[arg(long, value_enum, value_delimiter = ',')]
    sections: Option<Vec<stop::Section>>,
}

/// What a run measures, from the arguments.
pub(crate) struct Plan {
    pub quick: bool,
    pub sizes: Vec<u32>,
    pub image: (u32, u32),
    pub threads: usize,
    pub frames: u32,
    pub rounds: u32,
    pub path: hc_pipeline::CameraPath,
    pub path_file: PathBuf,
    pub out: PathBuf,
    pub data: PathBuf,
    /// Notices the sections' runs raised (`rig::Rig` adds them).
    pub notices: Notices,
}

/// Notices about what a run rendered, each kept once, handed out as they come.
#[derive(Default)]
pub(crate) struct Notices {
    all: std::sync::Mutex<(Vec<String>, usize)>,
}

impl Notices {
    /// Adds `line` unless it is already there.
    pub(crate) fn add(&self, line: String) {
        let mut g = self
            .all
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if !g.0.contains(&line) {
            g.0.push(line);
        }
    }
    /// The notices added since the last call.
    fn take_new(&self) -> Vec<String> {
        let mut g = self
            .all
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let from = g.1;
        g.1 = g.0.len();
        g.0[from..].to_vec()
    }
}

/// Everything a run measured: `results.json`. A section is `None` (null) until it finishes,
/// or when it was not selected.
#[derive(Serialize)]
pub(crate) struct Results {
    pub machine: machine::Machine,
    pub config: Config,
    pub sections: stop::Sections,
    pub prep: Option<Vec<prep::PrepRow>>,
    pub methods: Option<Vec<methods::MethodRow>>,
    pub gpu: Option<gpu::GpuSection>,
    pub accuracy: Option<accuracy::AccuracySection>,
    pub memory: Option<memory::MemorySection>,
    pub scenes: Option<scene::SceneSection>,
    pub bounds: Option<bounds::BoundsSection>,
    pub auto: Option<auto::AutoSection>,
    pub frames: Option<frames::FramesSection>,
    pub scale: Option<Vec<scale::ScaleRow>>,
    /// Issue 6's targets, judged from the methods section.
    pub targets: Vec<Target>,
    /// Notices about what was rendered (a camera below the ground), one line each.
    pub notices: Vec<String>,
    pub elapsed_s: f64,
}

/// The run's settings, recorded with its results.
#[derive(Serialize)]
pub(crate) struct Config {
    pub quick: bool,
    pub sizes: Vec<u32>,
    pub image: (u32, u32),
    pub threads: usize,
    pub frames: u32,
    pub rounds: u32,
    pub path: String,
    pub distance_source: String,
    pub command: String,
}

/// One of issue 6's targets and whether this run met it.
#[derive(Serialize, Clone)]
pub(crate) struct Target {
    pub what: String,
    pub goal: String,
    pub measured: String,
    pub met: Option<bool>,
}

/// The progress bar and the phase names it shows; where stderr is not a terminal (CI logs,
/// `nohup`), a line per step instead.
pub(crate) struct Progress {
    bar: ProgressBar,
    lines: bool,
    t0: Instant,
}

impl Progress {
    fn new(steps: u64) -> Self {
        let lines = !std::io::IsTerminal::is_terminal(&std::io::stderr());
        let bar = ProgressBar::with_draw_target(Some(steps), ProgressDrawTarget::stderr());
        if let Ok(style) =
            ProgressStyle::with_template("{elapsed:>5} [{bar:32}] {pos}/{len} {wide_msg}")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        Progress {
            bar,
            lines,
            t0: Instant::now(),
        }
    }
    /// Names the step about to run.
    pub(crate) fn step(&self, what: impl Into<String>) {
        let what = what.into();
        if self.lines {
            eprintln!(
                "bench [{:>4.0} s] {}/{} {what}",
                self.t0.elapsed().as_secs_f64(),
                self.bar.position() + 1,
                self.bar.length().unwrap_or(0)
            );
        }
        self.bar.set_message(what);
    }
    /// One step done.
    pub(crate) fn done(&self) {
        self.bar.inc(1);
    }
}

/// The run's plan from the arguments, with its inputs checked and its output directory made.
fn plan_of(a: &BenchArgs) -> Result<Plan> {
    let quick = a.quick;
    let sizes = a.sizes.clone().unwrap_or_else(|| {
        if quick {
            vec![512, 1024]
        } else {
            vec![1024, 2048, 4096, 8192, 16384, 32768]
        }
    });
    if sizes.is_empty() || sizes.iter().any(|&s| !(17..=65536).contains(&s)) {
        bail!("--sizes: every size must be 17 to 65536 samples a side");
    }
    // The error names the file.
    let path = hc_pipeline::CameraPath::load(&a.path)?;
    for f in ["ps_height_1k.png", "half_dome_ned.asc"] {
        if !a.data.join(f).is_file() {
            bail!(
                "{}: the bundled real DEM is missing (--data names the directory holding it)",
                a.data.join(f).display()
            );
        }
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the output directory", a.out.display()))?;
    Ok(Plan {
        quick,
        sizes,
        image: a
            .size
            .unwrap_or(if quick { (320, 240) } else { (800, 600) }),
        threads: a
            .threads
            .map_or_else(hc_jobs::available_threads, usize::from),
        frames: a.frames.unwrap_or(if quick { 3 } else { 8 }),
        rounds: a.rounds.unwrap_or(if quick { 1 } else { 3 }),
        path,
        path_file: a.path.clone(),
        out: a.out.clone(),
        data: a.data.clone(),
        notices: Notices::default(),
    })
}

/// The Vulkan device the sections share, unless `--distance cpu` (or none opens and the
/// distance source was not forced).
fn open_gpu(a: &BenchArgs) -> Result<Option<Arc<hc_gpu::Gpu>>> {
    Ok(match a.distance {
        DistanceArg::Cpu => None,
        d => {
            let opts = hc_gpu::GpuOptions {
                device: a.device.clone(),
                ..hc_gpu::GpuOptions::from_env()
            };
            match hc_gpu::Gpu::new(&opts) {
                Ok(g) => Some(Arc::new(g)),
                Err(e) if d == DistanceArg::Vulkan => bail!("--distance vulkan: {e}"),
                Err(e) => {
                    eprintln!(
                        "heightcast: notice: {e}; the GPU module section is left out and raster/hybrid use the cpu distance source"
                    );
                    None
                }
            }
        }
    })
}

/// The sections to run: those asked for, and `prep`, which writes the packs they render.
fn selected_sections(a: &BenchArgs) -> Vec<stop::Section> {
    match &a.sections {
        None => stop::Section::ALL.to_vec(),
        Some(v) => {
            let mut v = v.clone();
            v.push(stop::Section::Prep);
            v.sort();
            v.dedup();
            v
        }
    }
}

/// The progress bar's steps: every selected section's runs.
fn progress_steps(
    plan: &Plan,
    terrains: &[prep::TerrainSpec],
    selected: &[stop::Section],
    gpu: bool,
) -> u64 {
    let on = |s: stop::Section| selected.contains(&s);
    let steps_of = |s: stop::Section, n: u64| if on(s) { n } else { 0 };
    prep::steps(terrains)
        + steps_of(
            stop::Section::Methods,
            methods::steps(
                plan,
                terrains
                    .iter()
                    .filter(|t| {
                        t.side
                            .is_none_or(|s| u64::from(s).pow(2) <= SECTIONS_MAX_SAMPLES)
                    })
                    .count(),
            ),
        )
        + steps_of(stop::Section::Gpu, gpu::steps(plan, gpu))
        + steps_of(stop::Section::Accuracy, accuracy::steps(plan))
        + steps_of(stop::Section::Memory, 1)
        + steps_of(stop::Section::Scenes, scene::steps(plan))
        + steps_of(stop::Section::Bounds, bounds::steps(plan))
        + steps_of(stop::Section::Auto, auto::steps(plan))
        + steps_of(
            stop::Section::Frames,
            frames::steps(
                plan,
                terrains
                    .iter()
                    .filter(|t| {
                        t.side
                            .is_some_and(|s| u64::from(s).pow(2) <= SECTIONS_MAX_SAMPLES)
                    })
                    .count(),
            ),
        )
        + steps_of(stop::Section::Scale, scale::steps(plan.sizes.len()))
}

/// Runs the benchmark `a` asks for, writing its outputs as each section ends.
pub fn run(a: &BenchArgs) -> Result<()> {
    let t0 = Instant::now();
    let plan = plan_of(a)?;
    plot::register_font()?;
    let gpu = open_gpu(a)?;
    let machine = machine::Machine::probe(gpu.as_deref());
    let terrains = prep::terrain_specs(&plan);
    let selected = selected_sections(a);
    let on = |s: stop::Section| selected.contains(&s);
    // Files of an earlier run in DIR would pass for this run's: gone before anything starts.
    report::remove_outputs(&plan.out)?;
    let ledger = stop::Ledger::start(
        &selected,
        &plan.out,
        stop::Scratch {
            dir: plan.out.join("packs"),
            stems: terrains.iter().map(prep::TerrainSpec::file_stem).collect(),
            keep_packs: a.keep_packs,
        },
        t0,
    )?;
    let steps = progress_steps(&plan, &terrains, &selected, gpu.is_some());
    let progress = Progress::new(steps);
    let mut results = Results {
        machine,
        config: Config {
            quick: plan.quick,
            sizes: plan.sizes.clone(),
            image: plan.image,
            threads: plan.threads,
            frames: plan.frames,
            rounds: plan.rounds,
            path: plan.path_file.display().to_string(),
            distance_source: if gpu.is_some() { "vulkan" } else { "cpu" }.into(),
            command: std::env::args().collect::<Vec<_>>().join(" "),
        },
        sections: ledger.sections(),
        prep: None,
        methods: None,
        gpu: None,
        accuracy: None,
        memory: None,
        scenes: None,
        bounds: None,
        auto: None,
        frames: None,
        scale: None,
        targets: Vec::new(),
        notices: Vec::new(),
        elapsed_s: 0.0,
    };
    // Writes every finished section's files; the notices so far go to stderr once each.
    let finish = |results: &mut Results, section: stop::Section| -> Result<()> {
        ledger.finished(section, |sections| {
            results.sections = sections.clone();
            results.elapsed_s = t0.elapsed().as_secs_f64();
            for n in plan.notices.take_new() {
                progress
                    .bar
                    .suspend(|| eprintln!("heightcast: notice: {n}"));
                results.notices.push(n);
            }
            report::write(&plan, results)
        })
    };
    let (prep_rows, all_packs) = prep::run(&plan, &terrains, &progress)?;
    // The sections comparing methods keep to fields up to 16384^2; larger ones are `scale`'s.
    let packs: Vec<prep::PackInfo> = all_packs
        .iter()
        .filter(|p| p.samples() <= SECTIONS_MAX_SAMPLES)
        .cloned()
        .collect();
    results.prep = Some(prep_rows);
    finish(&mut results, stop::Section::Prep)?;
    if on(stop::Section::Methods) {
        let rows = methods::run(&plan, &packs, gpu.as_ref(), &progress)?;
        results.targets = methods::targets(&plan, &rows);
        results.methods = Some(rows);
        finish(&mut results, stop::Section::Methods)?;
    }
    if on(stop::Section::Gpu) {
        results.gpu = Some(gpu::run(&plan, &packs, gpu.as_ref(), &progress)?);
        finish(&mut results, stop::Section::Gpu)?;
    }
    if on(stop::Section::Accuracy) {
        results.accuracy = Some(accuracy::run(&plan, &packs, gpu.as_ref(), &progress)?);
        finish(&mut results, stop::Section::Accuracy)?;
    }
    if on(stop::Section::Memory) {
        progress.step("memory");
        results.memory = Some(memory::run(&packs, &results.machine)?);
        progress.done();
        finish(&mut results, stop::Section::Memory)?;
    }
    if on(stop::Section::Scenes) {
        results.scenes = Some(scene::run(&plan, &packs, gpu.as_ref(), &progress)?);
        finish(&mut results, stop::Section::Scenes)?;
    }
    if on(stop::Section::Bounds) {
        results.bounds = Some(bounds::run(&plan, &packs, gpu.as_ref(), &progress)?);
        finish(&mut results, stop::Section::Bounds)?;
    }
    if on(stop::Section::Auto) {
        results.auto = Some(auto::run(&plan, &packs, gpu.as_ref(), &progress)?);
        finish(&mut results, stop::Section::Auto)?;
    }
    if on(stop::Section::Frames) {
        results.frames = Some(frames::run(&plan, &packs, gpu.as_ref(), &progress)?);
        finish(&mut results, stop::Section::Frames)?;
    }
    if on(stop::Section::Scale) {
        // Last: it drops every pack from the page cache.
        results.scale = Some(scale::run(&plan, &all_packs, gpu.as_ref(), &progress)?);
        finish(&mut results, stop::Section::Scale)?;
    }
    progress.bar.finish_and_clear();
    drop(ledger);
    report::print_summary(&plan, &results);
    Ok(())
}
