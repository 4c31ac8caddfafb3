//! `heightcast view`: fly over a pack in a window (the viewer crate), on the same session as
//! every other command.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use hc_session::SessionArgs;

#[derive(Args)]
pub(crate) struct ViewArgs {
    #[command(flatten)]
    session: SessionArgs,
    /// Timed input to play (keys, mouse look, scroll, resize, screenshot, quit): see
    /// crates/viewer/src/script.rs for the format.
    #[arg(long)]
    script: Option<PathBuf>,
    /// Present at the display's rate (FIFO) instead of never throttling the pipeline.
    #[arg(long)]
    vsync: bool,
    /// Let the eye go below the surface.
    #[arg(long)]
    allow_below: bool,
    /// Folder for screenshots (F12): PNG and the camera beside it.
    #[arg(long, default_value = ".")]
    screenshots: PathBuf,
    /// Write the flown camera as a camera path (configs/paths format) when the viewer closes;
    /// `view --path` and `render --path` replay it frame for frame (with the same --method).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Fly a camera path frame for frame (as `render --path`), then close.
    #[arg(long)]
    path: Option<PathBuf>,
    /// Stream every frame's statistics (the --stats-jsonl schema) to the clients of a Unix
    /// socket at this path, and take their commands (method, level, effect, pause, resume,
    /// screenshot): the terminal profiler's attach point.
    #[arg(long)]
    stats_socket: Option<PathBuf>,
    /// Show frames with a CPU blit and the cpu distance source instead of a Vulkan swapchain
    /// (what the viewer falls back to, saying so, where Vulkan cannot present).
    #[arg(long)]
    cpu_blit: bool,
}

pub(crate) fn run(a: &ViewArgs) -> Result<()> {
    let cfg = a.session.config()?;
    if !a.screenshots.is_dir() {
        // Not fatal: the viewer runs, and each screenshot says why it was not written.
        eprintln!(
            "heightcast: error: {}: not a directory (--screenshots); screenshots will fail",
            a.screenshots.display()
        );
    }
    let script = match &a.script {
        Some(p) => {
            let (s, errors) = hc_viewer::Script::load(p);
            for e in &errors {
                eprintln!("heightcast: error: {e} (line skipped)");
            }
            Some(s)
        }
        None => None,
    };
    if let Some(out) = &a.record {
        crate::check_out_dir(out, "--record")?;
    }
    let path = a
        .path
        .as_ref()
        .map(|p| hc_pipeline::CameraPath::load(p))
        .transpose()?;
    let pack = hc_field::Pack::open(&cfg.pack)?;
    let report = hc_viewer::run(
        &cfg,
        pack,
        hc_viewer::ViewerOptions {
            vsync: a.vsync,
            allow_below: a.allow_below,
            script,
            screenshot_dir: a.screenshots.clone(),
            record: a.record.clone(),
            path,
            stats_socket: a.stats_socket.clone(),
            cpu_blit: a.cpu_blit,
        },
    )?;
    let s = &report.stats;
    println!(
        "viewed {} frames ({}): {:.1} frames/s at the end; last frame: distance {:.1} ms ({}), cast {:.1} ms, display {:.1} ms, {}-bound; {} screenshots",
        report.summary.as_ref().map_or(0, |r| r.frames),
        report.present_mode.unwrap_or("not presented"),
        s.fps,
        s.distance_ms,
        s.source,
        s.cast_ms,
        s.display_ms,
        s.bound,
        report.screenshots.len()
    );
    if let Some((frames, ms)) = s.latency {
        println!("last switch: on screen {frames} frames ({ms:.0} ms) after its key");
    }
    if !report.validation.is_empty() {
        for m in &report.validation {
            eprintln!("heightcast: validation: {m}");
        }
        bail!("{} Vulkan validation messages", report.validation.len());
    }
    Ok(())
}
