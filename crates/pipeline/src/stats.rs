//! The stats stream: per frame, every stage's time and idle time, the tile timings, and which
//! stage bounds the frame rate. Observers receive it on the display thread; [`JsonLines`]
//! writes it as one JSON object a line (`--stats-jsonl`, the terminal profiler's input) and
//! [`ChannelObserver`] sends it to another thread.

use std::io::Write;

use serde::Serialize;
use serde::ser::{SerializeSeq, Serializer};

use crate::stages::{Observer, StageError};
use crate::view::{Changes, View};
use crate::workspace::{StageTimings, TileBuf, Workspace};
use hc_jobs::{JobLog, JobRecord, WorkerRecord};

/// A stage of the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// Distance buffer (GPU module or `cpu` source).
    Distance,
    /// Casting and shading on the job system.
    Cast,
    /// The sink (window, PNG, null).
    Display,
}

impl Stage {
    /// The stage's name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Distance => "distance",
            Stage::Cast => "cast",
            Stage::Display => "display",
        }
    }
}

/// One frame's statistics, borrowed from its workspace.
#[derive(Clone, Copy, Debug)]
pub struct FrameStats<'a> {
    /// Frame number.
    pub frame: u64,
    /// Whether the stages ran as a pipeline (else one after the other).
    pub pipelined: bool,
    /// The frame's scene state.
    pub view: &'a View,
    /// What changed since the previous frame.
    pub changes: Changes,
    /// Stage spans and waits.
    pub timings: &'a StageTimings,
    /// Time from the previous frame's display to this one's (its first: from the start).
    pub interval_ns: u64,
    /// Per-tile job records and per-worker totals.
    pub jobs: &'a JobLog,
    /// The tiles (pixels and per-tile work counters).
    pub tiles: &'a [TileBuf],
    /// Name of the distance source.
    pub distance_source: &'static str,
}

impl<'a> FrameStats<'a> {
    /// Statistics of a finished workspace.
    pub fn of(
        ws: &'a Workspace,
        pipelined: bool,
        interval_ns: u64,
        distance_source: &'static str,
    ) -> Self {
        FrameStats {
            frame: ws.frame,
            pipelined,
            view: &ws.view,
            changes: ws.changes,
            timings: &ws.timings,
            interval_ns,
            jobs: &ws.jobs,
            tiles: &ws.color.tiles,
            distance_source,
        }
    }

    /// The stage that bounds the frame rate. Pipelined, the distance and display stages share
    /// the GPU/display thread and the cast stage runs beside it, so the frame takes the longer
    /// of cast and distance + display; run one after the other, the longest stage.
    pub fn bound(&self) -> Stage {
        let (d, c, s) = (
            self.timings.distance.ms(),
            self.timings.cast.ms(),
            self.timings.display.ms(),
        );
        let gpu_side = if d >= s {
            Stage::Distance
        } else {
            Stage::Display
        };
        if self.pipelined {
            if c >= d + s { Stage::Cast } else { gpu_side }
        } else if c >= d.max(s) {
            Stage::Cast
        } else {
            gpu_side
        }
    }
}

/// Writes each frame's statistics as one JSON object per line.
///
/// Fields: `frame`, `pipelined`, `method`, `level`, `size` ([w, h]), `changes` (names),
/// `distance_source`, `distance_ms`, `cast_ms`, `display_ms`, `cast_idle_ms`,
/// `gpu_thread_idle_ms`, `interval_ms`, `latency_ms` (distance start to display end), `bound`,
/// `rays`, `hits`, `cells`, `tests`, `steals`, `utilisation` (workers' busy fraction of the
/// cast stage), `workers` ([jobs, steals, busy_ms] each) and `tiles` ([x0, y0, w, h,
/// start_us, end_us, worker, stolen, rays, cells] each, start and end from the cast stage's
/// start).
pub struct JsonLines<W: Write> {
    out: W,
}

impl<W: Write> JsonLines<W> {
    /// Writes to `out` (wrap a file in a `BufWriter`).
    pub fn new(out: W) -> Self {
        JsonLines { out }
    }
    /// The writer back, flushed.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

struct Names(Changes);
impl Serialize for Names {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.names())
    }
}

struct Workers<'a>(&'a [WorkerRecord]);
impl Serialize for Workers<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for w in self.0 {
            seq.serialize_element(&(w.jobs, w.steals, w.busy_ns as f64 * 1e-6))?;
        }
        seq.end()
    }
}

struct Tiles<'a>(&'a [TileBuf], &'a [JobRecord]);
impl Serialize for Tiles<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for (tb, r) in self.0.iter().zip(self.1) {
            let t = tb.tile;
            seq.serialize_element(&(
                t.x0,
                t.y0,
                t.w,
                t.h,
                r.start_ns / 1000,
                r.end_ns / 1000,
                r.worker,
                r.stolen,
                tb.stats.rays,
                tb.stats.work.cells,
            ))?;
        }
        seq.end()
    }
}

#[derive(Serialize)]
struct Line<'a> {
    frame: u64,
    pipelined: bool,
    method: &'static str,
    level: usize,
    size: [u32; 2],
    changes: Names,
    distance_source: &'static str,
    distance_ms: f64,
    cast_ms: f64,
    display_ms: f64,
    cast_idle_ms: f64,
    gpu_thread_idle_ms: f64,
    interval_ms: f64,
    latency_ms: f64,
    bound: &'static str,
    rays: u64,
    hits: u64,
    cells: u64,
    tests: u64,
    steals: u32,
    utilisation: f64,
    workers: Workers<'a>,
    tiles: Tiles<'a>,
}

impl<W: Write> Observer for JsonLines<W> {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        let (mut rays, mut hits, mut cells, mut tests) = (0, 0, 0, 0);
        for tb in st.tiles {
            rays += tb.stats.rays;
            hits += tb.stats.hits;
            cells += tb.stats.work.cells;
            tests += tb.stats.work.tests;
        }
        let t = st.timings;
        let line = Line {
            frame: st.frame,
            pipelined: st.pipelined,
            method: st.view.method.name(),
            level: st.view.level,
            size: [st.view.camera.width, st.view.camera.height],
            changes: Names(st.changes),
            distance_source: st.distance_source,
            distance_ms: t.distance.ms(),
            cast_ms: t.cast.ms(),
            display_ms: t.display.ms(),
            cast_idle_ms: t.cast_idle_ns as f64 * 1e-6,
            gpu_thread_idle_ms: t.gpu_thread_idle_ns as f64 * 1e-6,
            interval_ms: st.interval_ns as f64 * 1e-6,
            latency_ms: t.display.end_ns.saturating_sub(t.distance.start_ns) as f64 * 1e-6,
            bound: st.bound().name(),
            rays,
            hits,
            cells,
            tests,
            steals: st.jobs.steals(),
            utilisation: st.jobs.utilisation(),
            workers: Workers(&st.jobs.workers),
            tiles: Tiles(st.tiles, &st.jobs.jobs),
        };
        serde_json::to_writer(&mut self.out, &line)?;
        self.out.write_all(b"\n")?;
        Ok(())
    }
}

/// An owned copy of a frame's statistics, for another thread (the terminal profiler).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameReport {
    /// Frame number.
    pub frame: u64,
    /// Its scene state.
    pub view: View,
    /// What changed since the frame before.
    pub changes: Changes,
    /// Stage spans and waits.
    pub timings: StageTimings,
    /// Time since the previous frame's display.
    pub interval_ns: u64,
    /// The bounding stage.
    pub bound: Stage,
    /// Per-tile records, in job order.
    pub jobs: Vec<JobRecord>,
    /// Per-worker totals.
    pub workers: Vec<WorkerRecord>,
    /// Per-tile rectangles and work, in job order.
    pub tiles: Vec<(hc_cast::Tile, hc_cast::TileStats)>,
}

/// Sends a [`FrameReport`] per frame over a channel (allocates one per frame: it is a copy).
/// A receiver that has gone away is not an error: the pipeline keeps running.
pub struct ChannelObserver {
    tx: std::sync::mpsc::Sender<FrameReport>,
}

impl ChannelObserver {
    /// An observer and the receiving end of its stream.
    pub fn new() -> (Self, std::sync::mpsc::Receiver<FrameReport>) {
        let (tx, rx) = std::sync::mpsc::channel();
        (ChannelObserver { tx }, rx)
    }
}

impl Observer for ChannelObserver {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        let _ = self.tx.send(FrameReport {
            frame: st.frame,
            view: *st.view,
            changes: st.changes,
            timings: *st.timings,
            interval_ns: st.interval_ns,
            bound: st.bound(),
            jobs: st.jobs.jobs.clone(),
            workers: st.jobs.workers.clone(),
            tiles: st.tiles.iter().map(|t| (t.tile, t.stats)).collect(),
        });
        Ok(())
    }
}
