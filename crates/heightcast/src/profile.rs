//! `heightcast profile`: the terminal profiler (crate `hc-profile`) over the profiler's own
//! pipeline (the session every command builds, flying a camera path in a loop), a viewer
//! attached through its `--stats-socket`, or a replayed `--stats-jsonl` file. This file only
//! picks the source, sets up and restores the terminal, and prints what a run found.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use hc_pipeline::CameraPath;
use hc_profile::headless::{HeadlessOptions, Report};
use hc_profile::own::{Live, Own};
use hc_profile::{App, AppOptions, Attach, Control, Event, replay};
use hc_session::{GpuAccess, SessionArgs};

/// The default camera path, built in so that the profiler runs from any folder.
const FLYOVER: &str = include_str!("../../../configs/paths/flyover.toml");

#[derive(Args)]
pub(crate) struct ProfileArgs {
    #[command(flatten)]
    session: SessionArgs,
    /// Camera path the profiler's own pipeline flies in a loop (default: the flyover path of
    /// configs/paths/flyover.toml, built in).
    #[arg(long, conflicts_with_all = ["attach", "replay"])]
    path: Option<PathBuf>,
    /// Attach to a running `heightcast view --stats-socket SOCKET` instead of running a
    /// pipeline: its frames, and keys switch its method, level, profile and effects.
    #[arg(long, conflicts_with = "replay")]
    attach: Option<PathBuf>,
    /// Replay a `--stats-jsonl` file (render or view wrote it).
    #[arg(long)]
    replay: Option<PathBuf>,
    /// No terminal: measure, then write the statistics, the verdict and (with --sweep) the
    /// sweep's table to --json.
    #[arg(long, requires = "json")]
    headless: bool,
    /// Where --headless writes its report (JSON).
    #[arg(long, requires = "headless")]
    json: Option<PathBuf>,
    /// Frames the statistics cover with --headless, and frames each sweep step measures
    /// (default: one pass of the camera path; 60 attached; for a replay, its last configuration
    /// up to 120 frames).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    frames: Option<u32>,
    /// Measure a few bounding levels (and thread counts, in the own pipeline) and name the
    /// best and the balanced level: in the terminal UI at the start (the `w` key does it any
    /// time), with --headless after the statistics' frames.
    #[arg(long)]
    sweep: bool,
    /// Where `s` saves captures and `c` looks for them.
    #[arg(long, default_value = hc_profile::DEFAULT_DIR)]
    captures: PathBuf,
    /// Give up a --headless run after this many seconds.
    #[arg(long, default_value_t = 900)]
    timeout: u64,
}

pub(crate) fn run(a: &ProfileArgs) -> Result<()> {
    if !a.headless && !std::io::stdout().is_terminal() {
        bail!("standard output is not a terminal: run in one, or use --headless --json FILE");
    }
    if let Some(j) = &a.json {
        crate::check_out_dir(j, "--json")?;
    }
    let (tx, rx) = mpsc::channel();
    if let Some(sock) = &a.attach {
        let ctl = Attach::connect(sock, tx)?;
        return drive(a, rx, Box::new(ctl), 60, 24);
    }
    if let Some(file) = &a.replay {
        let ctl = replay(file, tx)?;
        return drive(a, rx, Box::new(ctl), u32::MAX, 0);
    }
    let cfg = a.session.config()?;
    let pack = hc_field::Pack::open(&cfg.pack)?;
    let path = match &a.path {
        Some(p) => CameraPath::load(p)?,
        None => CameraPath::parse(FLYOVER).context("the built-in flyover path")?,
    };
    let resolved = hc_session::Session::resolve(&cfg, &pack)?;
    let name = cfg.pack.file_name().map_or_else(
        || cfg.pack.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    // The session lives on the pipeline's thread (the GPU module's mapped buffers stay with
    // the thread that made them); it hands back the control and the path's length.
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(Own, u32), anyhow::Error>>();
    std::thread::scope(|s| {
        let (cfg, pack, path) = (&cfg, &pack, &path);
        let mut available = Some(resolved.available);
        let runner = std::thread::Builder::new()
            .name("profile-pipeline".into())
            .spawn_scoped(s, move || {
                let built = (|| {
                    let session = hc_session::Session::new(cfg, pack, GpuAccess::Open)?;
                    let source = session.path_source(path, None)?;
                    Ok::<_, anyhow::Error>((session, source))
                })();
                let (mut session, source) = match built {
                    Ok(b) => b,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                for n in session.notices() {
                    eprintln!("heightcast: {n}");
                    let _ = tx.send(Event::Notice(n.clone()));
                }
                let live = Live::new(&session);
                let what = format!("{name}, own pipeline");
                let own = Own::new(
                    live.clone(),
                    &session,
                    available.take().unwrap_or_default(),
                    what,
                );
                if ready_tx.send(Ok((own, source.frames()))).is_err() {
                    return;
                }
                hc_profile::own::run(&mut session, &source, &live, &tx);
            })
            .context("cannot start the pipeline thread")?;
        let started = ready_rx
            .recv()
            .map_err(|_| anyhow!("the pipeline thread stopped before it started"))
            .and_then(|r| r);
        let r = match started {
            Ok((own, frames)) => {
                let live = own.live();
                let r = drive(a, rx, Box::new(own), frames, frames);
                live.quit();
                r
            }
            Err(e) => Err(e),
        };
        if runner.join().is_err() {
            bail!("the pipeline thread panicked");
        }
        r
    })
}

/// The thread counts a sweep tries: one, half the cores and all of them.
fn thread_counts() -> Vec<usize> {
    let n = hc_jobs::available_threads().max(1);
    let mut v = vec![1, n / 2, n];
    v.retain(|&k| k >= 1);
    v.dedup();
    v
}

/// Runs the terminal UI, or the headless measurement, on a source.
fn drive(
    a: &ProfileArgs,
    rx: mpsc::Receiver<Event>,
    mut ctl: Box<dyn Control>,
    default_frames: u32,
    default_step: u32,
) -> Result<()> {
    let step = a.frames.unwrap_or(default_step.max(8)) as usize;
    if a.headless {
        let opts = HeadlessOptions {
            frames: a.frames.unwrap_or(default_frames) as usize,
            sweep: a.sweep.then(|| (step, thread_counts())),
            timeout: Duration::from_secs(a.timeout),
        };
        let report = hc_profile::headless::run(&rx, ctl.as_mut(), &opts);
        print_report(&report);
        if let Some(out) = &a.json {
            hc_field::write_atomically(out, |w| {
                serde_json::to_writer_pretty(&mut *w, &report).map_err(std::io::Error::other)
            })
            .with_context(|| format!("{}: cannot write", out.display()))?;
            println!("report: {}", out.display());
        }
        if report.frames == 0 {
            bail!(
                "no frames measured: {}",
                report.ended.as_deref().unwrap_or("the source sent none")
            );
        }
        return Ok(());
    }
    let mut app = App::new(
        rx,
        ctl,
        AppOptions {
            captures: a.captures.clone(),
            sweep_frames: step,
            thread_counts: thread_counts(),
            sweep_at_start: a.sweep,
        },
    );
    ratatui::run(|t| app.run(t)).context("the terminal")?;
    if let Some(v) = app.verdict() {
        println!("{}\n-> {}", v.headline, v.advice);
    }
    Ok(())
}

fn print_report(r: &Report) {
    println!(
        "{}: {} frames, {:.2} frames/s, {:.1} cells/ray",
        r.source, r.frames, r.fps, r.cells_per_ray
    );
    if let Some(v) = &r.verdict {
        println!("{}\n-> {}", v.headline, v.advice);
    }
    if let Some(s) = &r.sweep {
        println!("sweep: level threads distance_ms cast_ms cells/ray fps bound");
        for row in &s.rows {
            println!(
                "  {:>5} {:>7} {:>11.1} {:>7.1} {:>9.1} {:>6.2} {}",
                row.level,
                row.threads,
                row.distance_ms,
                row.cast_ms,
                row.cells_per_ray,
                row.fps,
                row.bound.name()
            );
        }
        for m in &s.skipped {
            println!("  skipped {m}");
        }
        if let (Some(b), Some(l)) = (&s.best, s.balanced_level) {
            println!(
                "best: level {} on {} threads ({:.2} frames/s); the stages balance at level {l}",
                b.level, b.threads, b.fps
            );
        }
    }
    for n in &r.notices {
        eprintln!("heightcast: {n}");
    }
    if let Some(e) = &r.ended {
        eprintln!("heightcast: {e}");
    }
}
