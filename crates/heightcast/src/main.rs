//! `heightcast`: GPU-assisted ray casting of height fields far larger than GPU memory.
//!
//! Subcommands: `prep` (offline preprocessing into a pack), `gen` (synthetic terrains),
//! `info` (what a pack holds), `render` (headless rendering), `view` (the interactive
//! viewer), `profile` (the terminal profiler), `bench` (the measurements).

mod gen_cmd;
mod info;
mod prep;
mod profile;
mod render;
mod view;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "heightcast",
    version,
    about = "Render height fields far larger than GPU memory"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Preprocess a DEM (and a colour texture) into a pack: heights, max pyramid, cell mipmap,
    /// texture mips.
    Prep(prep::PrepArgs),
    /// Generate a deterministic synthetic terrain (16-bit PNG, raw f32, or a pack).
    Gen(gen_cmd::GenArgs),
    /// Show what a pack holds, with sizes.
    Info(info::InfoArgs),
    /// Render a pack headless: PNG, PNG sequence or nothing, with statistics.
    Render(Box<render::RenderArgs>),
    /// Fly over a pack in a window: keys switch method, level and effects; F1 lists them.
    View(Box<view::ViewArgs>),
    /// The terminal profiler: which stage bounds the frame rate (GPU module, casters,
    /// display), which tiles cost most, and what to change; over its own pipeline, an
    /// attached viewer (--attach) or a stats file (--replay).
    #[command(mut_arg("pack", |a| a.required(false).required_unless_present_any(["attach", "replay"])))]
    Profile(Box<profile::ProfileArgs>),
    /// Measure every method, the GPU module, accuracy against time, memory and preprocessing;
    /// writes results.json, CSV tables, PNG plots and report.md.
    Bench(Box<hc_bench::BenchArgs>),
}

fn main() -> ExitCode {
    // Output into a closed pipe (`heightcast info PACK | head`) ends the program quietly, as
    // Unix tools do, instead of a panic in `println!`: Rust ignores SIGPIPE by default.
    // SAFETY: restoring a signal's default disposition before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Prep(a) => prep::run(&a),
        Command::Gen(a) => gen_cmd::run(&a),
        Command::Info(a) => info::run(&a),
        Command::Render(a) => render::run(&a),
        Command::Bench(a) => hc_bench::run(&a),
        Command::View(a) => view::run(&a),
        Command::Profile(a) => profile::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("heightcast: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Refuses an output path whose folder does not exist, before any work is done (`what`: the
/// option named in the message, or empty).
pub(crate) fn check_out_dir(out: &std::path::Path, what: &str) -> anyhow::Result<()> {
    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty())
        && !dir.is_dir()
    {
        let what = if what.is_empty() {
            String::new()
        } else {
            format!(" ({what})")
        };
        anyhow::bail!(
            "{}: cannot write: output directory does not exist{what}",
            out.display()
        );
    }
    Ok(())
}
