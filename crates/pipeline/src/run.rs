//! The pipeline (paper section 6.2, Figure 7, Table 1) and its sequential twin.
//!
//! Pipelined, the calling thread is the GPU/display thread — the distance stage and the
//! display stage share it, as they share the device in the paper — and a `cast-stage` thread
//! feeds the job system. Workspaces circulate in a ring: the GPU/display thread fills frame
//! N+1's distance buffer while the casters work on frame N, then shows frame N-1 and recycles
//! its workspace. Scene changes enter with a frame's view at the distance stage and so reach
//! the screen two cycles later (Table 1).
//!
//! Back-pressure: at most `workspaces - 2` frames wait for the caster besides the one it is
//! casting, so a slow cast stage stalls the distance stage rather than queueing frames; a
//! slow distance or display stage starves the caster (its idle time says so). Every blocking
//! point is a channel whose other end is dropped when its stage stops, so an error or panic in
//! any stage ends the run with that error, never a hang.

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

use crate::mailbox::{Empty, Receiver, Sender, mailbox};
use crate::stages::{CastStage, DistanceStage, FrameSource, Observer, Sink, StageError};
use crate::stats::{FrameStats, Stage};
use crate::view::{Changes, View};
use crate::workspace::{Span, Workspace};

/// How the pipeline runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PipelineConfig {
    /// Workspaces in the ring, at least 3 (one per stage, as in the paper). More let the
    /// distance stage run further ahead of the casters, absorbing jitter at the cost of
    /// latency.
    pub workspaces: usize,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig { workspaces: 3 }
    }
}

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A stage returned an error.
    #[error("{} stage, frame {frame}: {source}", stage_name(*.stage))]
    Stage {
        /// The stage (`None`: the frame source).
        stage: Option<Stage>,
        /// The frame it was working on.
        frame: u64,
        /// Its error.
        source: StageError,
    },
    /// A stage panicked (a bug); the run stopped cleanly.
    #[error("{} stage panicked at frame {frame}: {message}", stage_name(*.stage))]
    Panicked {
        /// The stage (`None`: the frame source).
        stage: Option<Stage>,
        /// The frame it was working on.
        frame: u64,
        /// The panic's message.
        message: String,
    },
    /// An observer (statistics) failed, e.g. its file could not be written.
    #[error("statistics, frame {frame}: {source}")]
    Observer {
        /// The frame.
        frame: u64,
        /// Its error.
        source: StageError,
    },
    /// Fewer workspaces than stages.
    #[error("pipeline configuration: at least 3 workspaces are needed (one per stage), got {0}")]
    TooFewWorkspaces(usize),
    /// The cast stage's thread did not start.
    #[error("pipeline configuration: cannot start the cast thread: {0}")]
    Thread(std::io::Error),
    /// A frame reached the display out of order (a bug, checked on every frame).
    #[error("frame {got} reached the display stage, expected {expected}")]
    OutOfOrder {
        /// The frame expected next.
        expected: u64,
        /// The frame that came.
        got: u64,
    },
}

fn stage_name(s: Option<Stage>) -> &'static str {
    s.map_or("frame source", Stage::name)
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

/// Runs `f` as stage `stage` of frame `frame`, turning an error or a panic into a
/// [`PipelineError`].
fn guarded<T>(
    stage: Option<Stage>,
    frame: u64,
    f: impl FnOnce() -> Result<T, StageError>,
) -> Result<T, PipelineError> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(source)) => Err(PipelineError::Stage {
            stage,
            frame,
            source,
        }),
        Err(p) => Err(PipelineError::Panicked {
            stage,
            frame,
            message: panic_message(p.as_ref()),
        }),
    }
}

/// Totals of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunSummary {
    /// Frames displayed.
    pub frames: u64,
    /// Wall time from the start to the last display, nanoseconds.
    pub wall_ns: u64,
    /// Busy nanoseconds per stage (distance, cast, display).
    pub busy_ns: [u64; 3],
    /// Nanoseconds the cast stage waited for input.
    pub cast_idle_ns: u64,
    /// Nanoseconds the GPU/display thread waited for cast frames.
    pub gpu_thread_idle_ns: u64,
    /// Frames bound by each stage (distance, cast, display).
    pub bound: [u64; 3],
}

impl RunSummary {
    /// Frames per second over the run.
    pub fn fps(&self) -> f64 {
        if self.wall_ns == 0 {
            0.0
        } else {
            self.frames as f64 / (self.wall_ns as f64 * 1e-9)
        }
    }
    fn add(&mut self, st: &FrameStats<'_>) {
        let t = st.timings;
        self.frames += 1;
        for (b, s) in self.busy_ns.iter_mut().zip([t.distance, t.cast, t.display]) {
            *b += s.end_ns.saturating_sub(s.start_ns);
        }
        self.cast_idle_ns += t.cast_idle_ns;
        self.gpu_thread_idle_ns += t.gpu_thread_idle_ns;
        self.bound[match st.bound() {
            Stage::Distance => 0,
            Stage::Cast => 1,
            Stage::Display => 2,
        }] += 1;
    }
}

/// The stages of a run, borrowed.
pub struct Stages<'s> {
    /// Where views come from.
    pub source: &'s mut dyn FrameSource,
    /// The distance stage.
    pub distance: &'s mut dyn DistanceStage,
    /// The cast stage.
    pub cast: &'s mut dyn CastStage,
    /// The display stage.
    pub sink: &'s mut dyn Sink,
    /// Statistics observers, called after the sink on every frame.
    pub observers: &'s mut [&'s mut dyn Observer],
}

/// The stages the GPU/display thread calls.
struct GpuSide<'a, 's> {
    source: &'a mut dyn FrameSource,
    distance: &'a mut dyn DistanceStage,
    sink: &'a mut dyn Sink,
    observers: &'a mut [&'s mut dyn Observer],
}

impl<'s> Stages<'s> {
    /// The GPU/display thread's stages, and the cast stage.
    fn split(self) -> (GpuSide<'s, 's>, &'s mut dyn CastStage) {
        let Stages {
            source,
            distance,
            cast,
            sink,
            observers,
        } = self;
        (
            GpuSide {
                source,
                distance,
                sink,
                observers,
            },
            cast,
        )
    }
}

/// The GPU/display thread's part of a frame's start: the source's view, then the distance
/// stage's `submit`. `Ok(None)` when the source is exhausted, else when the stage began.
fn start_frame(
    st: &mut GpuSide<'_, '_>,
    ws: &mut Workspace,
    frame: u64,
    prev: &mut Option<View>,
    epoch: Instant,
) -> Result<Option<u64>, PipelineError> {
    let Some(view) = guarded(None, frame, || st.source.next_view(frame))? else {
        return Ok(None);
    };
    let changes = Changes::between(prev.as_ref(), &view);
    *prev = Some(view);
    ws.begin(frame, view, changes);
    let start = ns(epoch);
    if view.method.needs_distance() {
        let dist = &mut *st.distance;
        guarded(Some(Stage::Distance), frame, || dist.submit(&view))?;
        ws.timings.submit = Span {
            start_ns: start,
            end_ns: ns(epoch),
        };
    }
    Ok(Some(start))
}

/// The distance stage's `collect`; its span runs from `start`, less `away_ns` the thread
/// spent on other stages between submit and collect (while the device worked).
fn finish_frame(
    st: &mut GpuSide<'_, '_>,
    ws: &mut Workspace,
    start: u64,
    away_ns: u64,
    epoch: Instant,
) -> Result<(), PipelineError> {
    let view = ws.view;
    let collect_start = ns(epoch);
    if view.method.needs_distance() {
        let dist = &mut *st.distance;
        let out = &mut ws.distance;
        guarded(Some(Stage::Distance), ws.frame, || dist.collect(&view, out))?;
        ws.timings.detail = dist.detail();
    }
    let end = ns(epoch);
    if view.method.needs_distance() {
        ws.timings.collect = Span {
            start_ns: collect_start,
            end_ns: end,
        };
    }
    ws.timings.distance = Span {
        start_ns: (start + away_ns).min(end),
        end_ns: end,
    };
    Ok(())
}

/// The display stage and the observers for a cast frame.
fn end_frame(
    st: &mut GpuSide<'_, '_>,
    ws: &mut Workspace,
    pipelined: bool,
    last_display_end: &mut u64,
    summary: &mut RunSummary,
    epoch: Instant,
) -> Result<(), PipelineError> {
    let start = ns(epoch);
    let sink = &mut *st.sink;
    guarded(Some(Stage::Display), ws.frame, || sink.show(ws))?;
    let end = ns(epoch);
    ws.timings.display = Span {
        start_ns: start,
        end_ns: end,
    };
    // A frame whose method reads no distance buffer had no distance stage.
    let (name, device) = if ws.view.method.needs_distance() {
        (st.distance.name(), st.distance.device())
    } else {
        ("none", None)
    };
    let stats = FrameStats::of(ws, pipelined, end - *last_display_end, name, device);
    *last_display_end = end;
    summary.add(&stats);
    summary.wall_ns = end;
    for o in st.observers.iter_mut() {
        o.frame(&stats).map_err(|source| PipelineError::Observer {
            frame: ws.frame,
            source,
        })?;
    }
    Ok(())
}

fn ns(epoch: Instant) -> u64 {
    epoch.elapsed().as_nanos() as u64
}

fn cast_one(
    cast: &mut dyn CastStage,
    ws: &mut Workspace,
    last_end: &mut u64,
    epoch: Instant,
) -> Result<(), PipelineError> {
    let start = ns(epoch);
    ws.timings.cast_idle_ns = start.saturating_sub(*last_end);
    let r = guarded(Some(Stage::Cast), ws.frame, || cast.cast(ws));
    let end = ns(epoch);
    ws.timings.cast = Span {
        start_ns: start,
        end_ns: end,
    };
    *last_end = end;
    r
}

/// Runs the stages one after the other, frame by frame, on the calling thread (the
/// non-pipelined twin: same stages, same workspaces, same images).
pub fn run_sequential(st: Stages<'_>) -> Result<RunSummary, PipelineError> {
    let (mut st, cast) = st.split();
    let epoch = Instant::now();
    let mut summary = RunSummary::default();
    let mut prev = None;
    let mut ws: Option<Box<Workspace>> = None;
    let (mut last_cast_end, mut last_display_end) = (0u64, 0u64);
    for frame in 0.. {
        let w = ws.get_or_insert_with(|| Box::new(Workspace::new(placeholder_view())));
        let Some(start) = start_frame(&mut st, w, frame, &mut prev, epoch)? else {
            break;
        };
        finish_frame(&mut st, w, start, 0, epoch)?;
        cast_one(cast, w, &mut last_cast_end, epoch)?;
        end_frame(
            &mut st,
            w,
            false,
            &mut last_display_end,
            &mut summary,
            epoch,
        )?;
    }
    Ok(summary)
}

/// A view for a workspace that has not begun a frame (it is overwritten by the first).
fn placeholder_view() -> View {
    View {
        camera: hc_cast::Camera {
            eye: glam::DVec3::ZERO,
            yaw: 0.0,
            pitch: 0.0,
            fov_y: 1.0,
            width: 0,
            height: 0,
        },
        method: hc_cast::Method::Naive,
        bound: hc_cast::BoundKind::Pyramid,
        level: 1,
        effects: hc_cast::Effects::BASIC,
        surface: hc_cast::SurfaceKind::Bilinear,
        profile: 0,
        supersample: 1,
        auto: false,
        source: None,
    }
}

type Done = Result<Box<Workspace>, PipelineError>;

/// Runs the stages as a pipeline over a ring of workspaces (see the module docs). Returns
/// when the source is exhausted and every frame has been displayed, or with the first error
/// of any stage once every thread has stopped.
pub fn run_pipelined(cfg: &PipelineConfig, st: Stages<'_>) -> Result<RunSummary, PipelineError> {
    if cfg.workspaces < 3 {
        return Err(PipelineError::TooFewWorkspaces(cfg.workspaces));
    }
    let epoch = Instant::now();
    let max_in_cast = cfg.workspaces - 1;
    // Capacity = the ring: a send never blocks, since no more workspaces exist.
    let (to_cast, cast_rx) = mailbox::<Box<Workspace>>(cfg.workspaces);
    let (done_tx, from_cast) = mailbox::<Done>(cfg.workspaces);
    let (mut st, cast) = st.split();
    std::thread::scope(|scope| {
        let caster = std::thread::Builder::new()
            .name("cast-stage".into())
            .spawn_scoped(scope, move || cast_loop(cast, &cast_rx, &done_tx, epoch))
            .map_err(PipelineError::Thread)?;
        let r = gpu_display_loop(
            cfg.workspaces,
            max_in_cast,
            &mut st,
            to_cast,
            &from_cast,
            epoch,
        );
        // The loop dropped its sender: the caster drains and ends. Its frames still in the
        // done channel are dropped with the receiver.
        let joined = caster.join();
        drop(from_cast);
        match (r, joined) {
            (Err(e), _) => Err(e),
            (Ok(_), Err(p)) => Err(PipelineError::Panicked {
                stage: Some(Stage::Cast),
                frame: 0,
                message: panic_message(p.as_ref()),
            }),
            (Ok(s), Ok(())) => Ok(s),
        }
    })
}

fn cast_loop(
    cast: &mut dyn CastStage,
    rx: &Receiver<Box<Workspace>>,
    tx: &Sender<Done>,
    epoch: Instant,
) {
    let mut last_end = 0u64;
    while let Some(mut ws) = rx.recv() {
        let r = cast_one(cast, &mut ws, &mut last_end, epoch);
        let failed = r.is_err();
        if tx.send(r.map(|()| ws)).is_err() || failed {
            return; // the GPU/display thread has stopped, or we have
        }
    }
}

/// The display side of the GPU/display thread: what it has shown and the free ring.
struct Display<'r> {
    from_cast: &'r Receiver<Done>,
    free: VecDeque<Box<Workspace>>,
    in_cast: usize,
    next_display: u64,
    last_display_end: u64,
    summary: RunSummary,
}

impl Display<'_> {
    /// Shows a frame the caster has finished, if there is one, without waiting.
    fn try_show(
        &mut self,
        st: &mut GpuSide<'_, '_>,
        epoch: Instant,
    ) -> Result<bool, PipelineError> {
        match self.from_cast.try_recv() {
            Ok(done) => self.show(st, done?, 0, epoch).map(|()| true),
            Err(Empty::Now) => Ok(false),
            Err(Empty::Forever) => Err(caster_error(self.from_cast, self.next_display)),
        }
    }

    /// Waits for the caster's next frame and shows it.
    fn wait_and_show(
        &mut self,
        st: &mut GpuSide<'_, '_>,
        epoch: Instant,
    ) -> Result<(), PipelineError> {
        let wait = ns(epoch);
        let done = self
            .from_cast
            .recv()
            .ok_or_else(|| caster_error(self.from_cast, self.next_display))?;
        let idle = ns(epoch) - wait;
        self.show(st, done?, idle, epoch)
    }

    /// Shows a cast frame (checking the order) and returns its workspace to the free ring.
    fn show(
        &mut self,
        st: &mut GpuSide<'_, '_>,
        mut ws: Box<Workspace>,
        idle_ns: u64,
        epoch: Instant,
    ) -> Result<(), PipelineError> {
        self.in_cast -= 1;
        ws.timings.gpu_thread_idle_ns = idle_ns;
        if ws.frame != self.next_display {
            return Err(PipelineError::OutOfOrder {
                expected: self.next_display,
                got: ws.frame,
            });
        }
        self.next_display += 1;
        end_frame(
            st,
            &mut ws,
            true,
            &mut self.last_display_end,
            &mut self.summary,
            epoch,
        )?;
        self.free.push_back(ws);
        Ok(())
    }
}

fn gpu_display_loop(
    workspaces: usize,
    max_in_cast: usize,
    st: &mut GpuSide<'_, '_>,
    to_cast: Sender<Box<Workspace>>,
    from_cast: &Receiver<Done>,
    epoch: Instant,
) -> Result<RunSummary, PipelineError> {
    let mut shown = Display {
        from_cast,
        free: (0..workspaces)
            .map(|_| Box::new(Workspace::new(placeholder_view())))
            .collect(),
        in_cast: 0,
        next_display: 0,
        last_display_end: 0,
        summary: RunSummary::default(),
    };
    let mut prev = None;
    let mut next_frame = 0u64;
    let mut source_done = false;
    loop {
        // Display stage, without waiting: a frame the caster has finished.
        if shown.try_show(st, epoch)? {
            continue;
        }
        // Distance stage: the next frame, while the caster has room for it.
        if !source_done
            && shown.in_cast < max_in_cast
            && let Some(mut ws) = shown.free.pop_front()
        {
            if let Some(start) = start_frame(st, &mut ws, next_frame, &mut prev, epoch)? {
                // While the device works on this frame's distance buffer, show a frame the
                // caster has finished, if there is one (the GPU and display stages share this
                // thread, paper section 6.2).
                let away = ns(epoch);
                shown.try_show(st, epoch)?;
                let away = ns(epoch) - away;
                finish_frame(st, &mut ws, start, away, epoch)?;
                next_frame += 1;
                shown.in_cast += 1;
                if to_cast.send(ws).is_err() {
                    // The caster stopped; its error is in the done channel.
                    return Err(caster_error(from_cast, next_frame - 1));
                }
            } else {
                source_done = true;
                shown.free.push_front(ws);
            }
            continue;
        }
        if shown.in_cast == 0 {
            return Ok(shown.summary);
        }
        // Nothing to do but wait for the caster.
        shown.wait_and_show(st, epoch)?;
    }
}

fn caster_error(from_cast: &Receiver<Done>, frame: u64) -> PipelineError {
    while let Some(d) = from_cast.recv() {
        if let Err(e) = d {
            return e;
        }
    }
    PipelineError::Panicked {
        stage: Some(Stage::Cast),
        frame,
        message: "the cast stage stopped".into(),
    }
}
