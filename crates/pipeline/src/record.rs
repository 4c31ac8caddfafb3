//! The statistics stream's schema, in one place: the borrowed [`Line`] that [`crate::JsonLines`]
//! writes (no allocation per frame) and the owned [`FrameRecord`] that readers parse it into —
//! the terminal profiler from a `--stats-jsonl` file, a viewer's `--stats-socket`, or its own
//! pipeline through [`crate::ChannelObserver`]. A test writes one and reads the other, so the
//! two cannot drift apart.
//!
//! One JSON object a line. Times are milliseconds; `spans` are `[start, end]` in milliseconds
//! since the pipeline started (`[0, 0]`: the stage did not run); each `tiles` entry is
//! `[x0, y0, w, h, start_us, end_us, worker, stolen, rays, cells]` with start and end in
//! microseconds from the cast stage's start; each `workers` entry is `[jobs, steals, busy_ms]`.
//! Fields added after the first version have defaults, so older files still load.

use serde::ser::{SerializeSeq, Serializer};
use serde::{Deserialize, Serialize};

use crate::stats::{FrameStats, Stage};
use crate::view::Changes;
use crate::workspace::{Span, TileBuf};
use hc_cast::Effects;
use hc_jobs::{JobRecord, WorkerRecord};

impl FrameRecord {
    /// The frame's volume as a summary says it ("level 4", "TIN 2", "chunks at 4 px", "no
    /// distance stage"), with "(auto)" when `--level auto` chose it.
    pub fn volume_name(&self) -> String {
        let needs = hc_cast::Method::from_name(&self.method).is_none_or(|m| m.needs_distance());
        let v = if needs {
            hc_cast::BoundSel {
                kind: self.volume,
                level: self.level,
            }
            .to_string()
        } else {
            "no distance stage".to_string()
        };
        if self.auto { format!("{v} (auto)") } else { v }
    }
}

/// One frame of the stream, owned.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Frame number.
    pub frame: u64,
    /// Whether the stages ran as a pipeline.
    pub pipelined: bool,
    /// Traversal method's name.
    pub method: String,
    /// Bounding level (the pyramid's, or the TIN's number: see `volume`).
    pub level: usize,
    /// The kind of bounding volume (`pyramid`, `tin`, `chunks`); older files: pyramid.
    #[serde(default)]
    pub volume: hc_cast::BoundKind,
    /// The method and volume were chosen by `--level auto`; older files: no.
    #[serde(default)]
    pub auto: bool,
    /// Render profile (index into the session's profiles).
    #[serde(default)]
    pub profile: u8,
    /// Its name, where the cast stage said.
    #[serde(default)]
    pub profile_name: Option<String>,
    /// Image size (the buffers: supersampled).
    pub size: [u32; 2],
    /// What changed since the frame before.
    pub changes: Vec<String>,
    /// The effects computed.
    #[serde(default)]
    pub effects: Vec<String>,
    /// The distance source (`vulkan`, `tiles`, `cpu`, `exact`, `none`).
    pub distance_source: String,
    /// The device it ran on, when a device did the work.
    #[serde(default)]
    pub device: Option<String>,
    /// Whether that device is a CPU implementation (lavapipe), sharing the casters' cores.
    #[serde(default)]
    pub device_cpu: bool,
    /// Distance stage's time on the GPU/display thread.
    pub distance_ms: f64,
    /// Cast stage's time.
    pub cast_ms: f64,
    /// Display stage's time.
    pub display_ms: f64,
    /// The cast stage's wait for this frame.
    pub cast_idle_ms: f64,
    /// The GPU/display thread's wait for the cast frame.
    pub gpu_thread_idle_ms: f64,
    /// From the previous frame's display to this one's.
    pub interval_ms: f64,
    /// From the distance stage's start to the display's end.
    pub latency_ms: f64,
    /// The stage that bounds the frame rate.
    pub bound: Stage,
    /// Primary rays.
    pub rays: u64,
    /// Rays that hit the surface.
    pub hits: u64,
    /// Cells visited.
    pub cells: u64,
    /// Intersection tests.
    pub tests: u64,
    /// Pixels whose nearest hit is one of the scene's objects.
    #[serde(default)]
    pub object_hits: u64,
    /// Nodes of the objects' BVH primary rays visited.
    #[serde(default)]
    pub object_nodes: u64,
    /// Triangles of the objects primary rays tested.
    #[serde(default)]
    pub object_tests: u64,
    /// Nodes of the objects' BVH shadow rays visited.
    #[serde(default)]
    pub object_shadow_nodes: u64,
    /// Steals in the job system.
    pub steals: u32,
    /// The workers' busy share of the cast stage.
    pub utilisation: f64,
    /// Triangles the distance stage drew.
    #[serde(default)]
    pub triangles: u64,
    /// The `tiles` source's rasterization inside the cast stage: CPU ms over the tiles.
    #[serde(default)]
    pub tile_starts_ms: f64,
    /// Triangles (cells' pairs and skirts) it rasterized, over the tiles.
    #[serde(default)]
    pub tile_starts_triangles: u64,
    /// Of the distance time, waiting for the device's fence.
    #[serde(default)]
    pub wait_ms: f64,
    /// Of it, copying the result back.
    #[serde(default)]
    pub readback_ms: f64,
    /// Of it, prefetching the pages the rays start in (`--prefetch`).
    #[serde(default)]
    pub prefetch_ms: f64,
    /// Pages the prefetch asked for.
    #[serde(default)]
    pub prefetch_pages: u64,
    /// Bytes of the pack resident when the distance stage ended (`--resident`).
    #[serde(default)]
    pub resident_bytes: Option<u64>,
    /// When each stage ran.
    #[serde(default)]
    pub spans: Spans,
    /// Per casting worker.
    pub workers: Vec<WorkerShare>,
    /// Per tile, in job order.
    pub tiles: Vec<TileRecord>,
}

/// When each stage ran, `[start, end]` milliseconds since the pipeline started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Spans {
    /// The distance stage (from its start to the end of `collect`).
    pub distance: [f64; 2],
    /// The cast stage.
    pub cast: [f64; 2],
    /// The display stage.
    pub display: [f64; 2],
    /// The distance stage's `submit`.
    pub submit: [f64; 2],
    /// Its `collect`.
    pub collect: [f64; 2],
}

/// A casting worker's share of a frame: `[jobs, steals, busy_ms]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "(u32, u32, f64)", into = "(u32, u32, f64)")]
pub struct WorkerShare {
    /// Tiles it cast.
    pub jobs: u32,
    /// Steals it made.
    pub steals: u32,
    /// Time inside tiles.
    pub busy_ms: f64,
}

impl From<(u32, u32, f64)> for WorkerShare {
    fn from((jobs, steals, busy_ms): (u32, u32, f64)) -> Self {
        WorkerShare {
            jobs,
            steals,
            busy_ms,
        }
    }
}
impl From<WorkerShare> for (u32, u32, f64) {
    fn from(w: WorkerShare) -> Self {
        (w.jobs, w.steals, w.busy_ms)
    }
}

type TileTuple = (u32, u32, u32, u32, u64, u64, u16, bool, u64, u64);

/// One tile of a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "TileTuple", into = "TileTuple")]
pub struct TileRecord {
    /// Left pixel.
    pub x0: u32,
    /// Top pixel.
    pub y0: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
    /// Start, microseconds from the cast stage's start.
    pub start_us: u64,
    /// End.
    pub end_us: u64,
    /// The worker that cast it.
    pub worker: u16,
    /// Whether it came to that worker by a steal.
    pub stolen: bool,
    /// Rays cast.
    pub rays: u64,
    /// Cells visited.
    pub cells: u64,
}

impl From<TileTuple> for TileRecord {
    fn from(t: TileTuple) -> Self {
        let (x0, y0, w, h, start_us, end_us, worker, stolen, rays, cells) = t;
        TileRecord {
            x0,
            y0,
            w,
            h,
            start_us,
            end_us,
            worker,
            stolen,
            rays,
            cells,
        }
    }
}
impl From<TileRecord> for TileTuple {
    fn from(t: TileRecord) -> Self {
        (
            t.x0, t.y0, t.w, t.h, t.start_us, t.end_us, t.worker, t.stolen, t.rays, t.cells,
        )
    }
}

impl TileRecord {
    fn of(tb: &TileBuf, r: &JobRecord) -> Self {
        let t = tb.tile;
        TileRecord {
            x0: t.x0,
            y0: t.y0,
            w: t.w,
            h: t.h,
            start_us: r.start_ns / 1000,
            end_us: r.end_ns / 1000,
            worker: r.worker,
            stolen: r.stolen,
            rays: tb.stats.rays,
            cells: tb.stats.work.cells,
        }
    }

    /// How long it took, milliseconds.
    pub fn ms(&self) -> f64 {
        self.end_us.saturating_sub(self.start_us) as f64 * 1e-3
    }
}

impl FrameRecord {
    /// The owned record of a frame (what [`Line`] writes).
    pub fn of(st: &FrameStats<'_>) -> Self {
        let l = Line::of(st);
        FrameRecord {
            frame: l.frame,
            pipelined: l.pipelined,
            method: l.method.into(),
            level: l.level,
            volume: l.volume,
            auto: l.auto,
            profile: l.profile,
            profile_name: l.profile_name.map(String::from),
            size: l.size,
            changes: st.changes.names().map(String::from).collect(),
            effects: st.view.effects.list().map(|e| e.name().into()).collect(),
            distance_source: l.distance_source.into(),
            device: l.device.map(String::from),
            device_cpu: l.device_cpu,
            distance_ms: l.distance_ms,
            cast_ms: l.cast_ms,
            display_ms: l.display_ms,
            cast_idle_ms: l.cast_idle_ms,
            gpu_thread_idle_ms: l.gpu_thread_idle_ms,
            interval_ms: l.interval_ms,
            latency_ms: l.latency_ms,
            bound: l.bound,
            rays: l.rays,
            hits: l.hits,
            cells: l.cells,
            tests: l.tests,
            object_hits: l.object_hits,
            object_nodes: l.object_nodes,
            object_tests: l.object_tests,
            object_shadow_nodes: l.object_shadow_nodes,
            steals: l.steals,
            utilisation: l.utilisation,
            triangles: l.triangles,
            tile_starts_ms: l.tile_starts_ms,
            tile_starts_triangles: l.tile_starts_triangles,
            wait_ms: l.wait_ms,
            readback_ms: l.readback_ms,
            prefetch_ms: l.prefetch_ms,
            prefetch_pages: l.prefetch_pages,
            resident_bytes: l.resident_bytes,
            spans: l.spans,
            workers: st.jobs.workers.iter().map(WorkerShare::of).collect(),
            tiles: st
                .tiles
                .iter()
                .zip(&st.jobs.jobs)
                .map(|(t, r)| TileRecord::of(t, r))
                .collect(),
        }
    }

    /// Parses one line of the stream.
    pub fn parse(line: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(line)
    }

    /// Cells visited per primary ray.
    pub fn cells_per_ray(&self) -> f64 {
        if self.rays == 0 {
            0.0
        } else {
            self.cells as f64 / self.rays as f64
        }
    }
}

impl WorkerShare {
    fn of(w: &WorkerRecord) -> Self {
        WorkerShare {
            jobs: w.jobs,
            steals: w.steals,
            busy_ms: w.busy_ns as f64 * 1e-6,
        }
    }
}

fn span_ms(s: Span) -> [f64; 2] {
    [s.start_ns as f64 * 1e-6, s.end_ns as f64 * 1e-6]
}

struct Names(Changes);
impl Serialize for Names {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.names())
    }
}

struct EffectNames(Effects);
impl Serialize for EffectNames {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.0.list().map(|e| e.name()))
    }
}

struct Workers<'a>(&'a [WorkerRecord]);
impl Serialize for Workers<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for w in self.0 {
            seq.serialize_element(&WorkerShare::of(w))?;
        }
        seq.end()
    }
}

struct Tiles<'a>(&'a [TileBuf], &'a [JobRecord]);
impl Serialize for Tiles<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for (tb, r) in self.0.iter().zip(self.1) {
            seq.serialize_element(&TileRecord::of(tb, r))?;
        }
        seq.end()
    }
}

/// A frame's line, borrowed from its statistics: serializes to what [`FrameRecord`] parses.
#[derive(Serialize)]
pub(crate) struct Line<'a> {
    frame: u64,
    pipelined: bool,
    method: &'static str,
    level: usize,
    volume: hc_cast::BoundKind,
    auto: bool,
    profile: u8,
    profile_name: Option<&'a str>,
    size: [u32; 2],
    changes: Names,
    effects: EffectNames,
    distance_source: &'static str,
    device: Option<&'a str>,
    device_cpu: bool,
    distance_ms: f64,
    cast_ms: f64,
    display_ms: f64,
    cast_idle_ms: f64,
    gpu_thread_idle_ms: f64,
    interval_ms: f64,
    latency_ms: f64,
    bound: Stage,
    rays: u64,
    hits: u64,
    cells: u64,
    tests: u64,
    object_hits: u64,
    object_nodes: u64,
    object_tests: u64,
    object_shadow_nodes: u64,
    steals: u32,
    utilisation: f64,
    triangles: u64,
    tile_starts_ms: f64,
    tile_starts_triangles: u64,
    wait_ms: f64,
    readback_ms: f64,
    prefetch_ms: f64,
    prefetch_pages: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    resident_bytes: Option<u64>,
    spans: Spans,
    workers: Workers<'a>,
    tiles: Tiles<'a>,
}

impl<'a> Line<'a> {
    pub(crate) fn of(st: &FrameStats<'a>) -> Self {
        let sum = st.totals();
        let t = st.timings;
        Line {
            frame: st.frame,
            pipelined: st.pipelined,
            method: st.view.method.name(),
            level: st.view.level,
            volume: st.view.bound,
            auto: st.view.auto,
            profile: st.view.profile,
            profile_name: st.profile_name,
            size: [st.view.camera.width, st.view.camera.height],
            changes: Names(st.changes),
            effects: EffectNames(st.view.effects),
            distance_source: st.distance_source,
            device: st.device.map(|d| d.0),
            device_cpu: st.device.is_some_and(|d| d.1),
            distance_ms: t.distance.ms(),
            cast_ms: t.cast.ms(),
            display_ms: t.display.ms(),
            cast_idle_ms: t.cast_idle_ns as f64 * 1e-6,
            gpu_thread_idle_ms: t.gpu_thread_idle_ns as f64 * 1e-6,
            interval_ms: st.interval_ns as f64 * 1e-6,
            latency_ms: t.display.end_ns.saturating_sub(t.distance.start_ns) as f64 * 1e-6,
            bound: st.bound(),
            rays: sum.rays,
            hits: sum.hits,
            cells: sum.work.cells,
            tests: sum.work.tests,
            object_hits: sum.object_hits,
            object_nodes: sum.object_work.nodes,
            object_tests: sum.object_work.tests,
            object_shadow_nodes: sum.object_shadow_work.nodes,
            steals: st.jobs.steals(),
            utilisation: st.jobs.utilisation(),
            triangles: t.detail.triangles,
            tile_starts_ms: sum.start_nanos as f64 * 1e-6,
            tile_starts_triangles: sum.start_triangles,
            wait_ms: t.detail.wait_ns as f64 * 1e-6,
            readback_ms: t.detail.readback_ns as f64 * 1e-6,
            prefetch_ms: t.detail.prefetch_ns as f64 * 1e-6,
            prefetch_pages: t.detail.prefetch_pages,
            resident_bytes: t.detail.resident_bytes,
            spans: Spans {
                distance: span_ms(t.distance),
                cast: span_ms(t.cast),
                display: span_ms(t.display),
                submit: span_ms(t.submit),
                collect: span_ms(t.collect),
            },
            workers: Workers(&st.jobs.workers),
            tiles: Tiles(st.tiles, &st.jobs.jobs),
        }
    }
}
