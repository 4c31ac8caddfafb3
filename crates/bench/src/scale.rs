//! Section 9, scale (issue 16): every generated terrain rendered along the path from its
//! mapped pack, cold (the pack dropped from the page cache before it is opened: the open's
//! checksum pass and the first frames read it from the disk) and warm (again, at once), each
//! with and without the prefetch of the pages the rays start in; with the pack's resident bytes
//! after each frame's distance stage. The terrains past 16384^2 (32768^2 in the default run,
//! 65536^2 with `--sizes`) are rendered here and prepared in `prep`; the other sections keep to
//! the smaller ones.

use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use hc_cast::Effects;
use hc_field::Pack;
use hc_pipeline::{NullSink, median};
use hc_session::{DistanceChoice, GpuAccess, Recorder, RenderConfig, RunMode, Session};
use serde::Serialize;

use super::prep::PackInfo;
use super::{Plan, Progress};

use crate::Results;
use crate::mem::bytes;
use crate::report::{absent, f1, f2, table};
use crate::stop::Section;

/// One run of one terrain.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct ScaleRow {
    pub terrain: String,
    pub side: u32,
    pub pack_bytes: u64,
    /// `cold` or `warm`.
    pub cache: &'static str,
    pub prefetch: bool,
    /// `Pack::open` (header and the bounds' checksums).
    pub open_ms: f64,
    pub frames: u64,
    /// Frames a second over the run (pipelined).
    pub fps: f64,
    /// The first frame: distance start to display end.
    pub first_frame_ms: f64,
    /// Median interval between frames after the first.
    pub frame_ms: f64,
    /// Resident bytes of the pack after the first and the last frame's distance stage.
    pub resident_first: u64,
    pub resident_last: u64,
    /// Pages the prefetch asked for over the run.
    pub prefetch_pages: u64,
    /// The frames each distance source served (`--distance auto`).
    pub sources: String,
}

/// Progress steps of this section.
pub(crate) fn steps(packs: usize) -> u64 {
    packs as u64
}

/// Runs the section over the generated terrains of `packs`.
pub(crate) fn run(
    plan: &Plan,
    packs: &[PackInfo],
    gpu: Option<&Arc<hc_gpu::Gpu>>,
    progress: &Progress,
) -> Result<Vec<ScaleRow>> {
    let mut rows = Vec::new();
    for p in packs.iter().filter(|p| p.kind == "generated") {
        progress.step(format!("scale: {}, cold and warm", p.name));
        // Interleaved: cold, warm, cold with prefetch, warm with prefetch.
        for prefetch in [false, true] {
            for cold in [true, false] {
                if cold {
                    hc_field::pack::evict_file(&p.path)?;
                }
                let t = Instant::now();
                let pack = Pack::open(&p.path)?;
                let open_ms = t.elapsed().as_secs_f64() * 1e3;
                let mut cfg = RenderConfig::new(&p.path);
                cfg.size = plan.image;
                cfg.threads = Some(plan.threads);
                cfg.effects = Some(Effects::BASIC.list().collect());
                // What a user flying over the pack gets: the GPU module on a real device, the
                // tiles source beside a CPU Vulkan device or none.
                cfg.distance = DistanceChoice::Auto;
                cfg.prefetch = prefetch;
                cfg.resident = true;
                let mut session = Session::new(&cfg, &pack, GpuAccess::Shared(gpu.cloned()))
                    .context("the scale section's session")?;
                let mut source = session.path_source(&plan.path, Some(plan.frames))?;
                let mut rec = Recorder::default();
                let summary = session.run(
                    &mut source,
                    &mut NullSink,
                    &mut [&mut rec],
                    RunMode::Pipelined { workspaces: 3 },
                )?;
                rows.push(ScaleRow {
                    terrain: p.name.clone(),
                    side: p.width,
                    pack_bytes: pack.file_len(),
                    cache: if cold { "cold" } else { "warm" },
                    prefetch,
                    open_ms,
                    frames: summary.frames,
                    fps: summary.fps(),
                    first_frame_ms: rec.latency.first().copied().unwrap_or(0.0),
                    frame_ms: median(rec.interval.get(1..).unwrap_or_default()),
                    resident_first: rec.resident.first().copied().unwrap_or(0),
                    resident_last: rec.resident.last().copied().unwrap_or(0),
                    prefetch_pages: rec.prefetch.iter().map(|p| p.0).sum(),
                    sources: super::frames::sources_line(&rec.source_counts()),
                });
            }
        }
        progress.done();
    }
    Ok(rows)
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(r: &Results) -> String {
    let mut o = String::new();
    o += "## Fields from the mapped pack, cold and warm (issue 16)\n\n";
    match &r.scale {
        None => absent(&mut o, r, Section::Scale),
        Some(rows) => {
            o += "Each generated terrain along the path, pipelined: cold (the pack dropped from the page cache before `Pack::open`, whose checksum pass over the bounds and the first frames then read it from the disk) and warm (run again at once), each without and with `--prefetch` (the pages the distance buffer's start cells fall in, asked for as soon as it is filled). Resident: the pack's bytes in memory (`mincore`) after the first and the last frame's distance stage. The distance stage is `--distance auto`'s (sources: the frames each served).\n\n";
            table(
                &mut o,
                &[
                    "terrain",
                    "pack",
                    "cache",
                    "prefetch",
                    "open ms",
                    "fps",
                    "first frame ms",
                    "frame ms",
                    "resident first",
                    "resident last",
                    "pages asked",
                    "sources",
                ],
                rows.iter().map(|x| {
                    vec![
                        x.terrain.clone(),
                        bytes(x.pack_bytes),
                        x.cache.to_string(),
                        if x.prefetch { "on" } else { "off" }.to_string(),
                        f1(x.open_ms),
                        f2(x.fps),
                        f1(x.first_frame_ms),
                        f1(x.frame_ms),
                        bytes(x.resident_first),
                        bytes(x.resident_last),
                        x.prefetch_pages.to_string(),
                        x.sources.clone(),
                    ]
                }),
            );
        }
    }
    o
}
