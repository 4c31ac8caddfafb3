//! The statistics stream's observers: [`JsonLines`] writes each frame as one JSON object a
//! line (`--stats-jsonl`, the terminal profiler's input) and [`ChannelObserver`] sends an owned
//! copy to another thread. The data they consume is in `stats.rs`.

use std::io::Write;

use serde::Serialize;
use serde::ser::{SerializeSeq, Serializer};

use crate::stages::{Observer, StageError};
use crate::stats::{FrameReport, FrameStats};
use crate::view::Changes;
use crate::workspace::TileBuf;
use hc_jobs::{JobRecord, WorkerRecord};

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
        let sum = st.totals();
        let (rays, hits, cells, tests) = (sum.rays, sum.hits, sum.work.cells, sum.work.tests);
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
