//! `--headless --json FILE`: the same statistics, verdict and (with `--sweep`) the sweep's
//! table, without a terminal, for scripts and CI.

use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::capture::Capture;
use crate::feed::{Control, Event};
use crate::model::{Config, Model, Stat};
use crate::sweep::{Left, Sweep, SweepRow, take_event};
use crate::verdict::Verdict;

/// What a headless run found.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// What made the frames.
    pub source: String,
    /// The verdict's label (`cast-bound`, `distance-bound (GPU)`, ...), when there were frames.
    pub bottleneck: Option<String>,
    /// The verdict.
    pub verdict: Option<Verdict>,
    /// The frames' configuration.
    pub config: Option<Config>,
    /// Frames the statistics are over.
    pub frames: usize,
    /// Frames per second (1000 / the median interval).
    pub fps: f64,
    /// Per series: label and statistic.
    pub stats: Vec<(String, Stat)>,
    /// Cells visited per ray.
    pub cells_per_ray: f64,
    /// The sweep, when asked for.
    pub sweep: Option<SweepReport>,
    /// Notices and errors the source sent.
    pub notices: Vec<String>,
    /// Why the source ended, if it did before the run was over.
    pub ended: Option<String>,
}

/// A sweep's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct SweepReport {
    /// Every measured configuration.
    pub rows: Vec<SweepRow>,
    /// The fastest.
    pub best: Option<SweepRow>,
    /// The level whose stages balance best.
    pub balanced_level: Option<usize>,
    /// Steps that could not be measured.
    pub skipped: Vec<String>,
}

/// What to measure.
#[derive(Clone, Debug)]
pub struct HeadlessOptions {
    /// Frames for the statistics (past the pipeline's filling).
    pub frames: usize,
    /// Sweep afterwards: frames a step, thread counts to try.
    pub sweep: Option<(usize, Vec<usize>)>,
    /// Give up after this long without the frames.
    pub timeout: Duration,
}

/// Takes events until the statistics have their frames (and the sweep is done), or the
/// source ends, or the time is up.
pub fn run(events: &Receiver<Event>, control: &mut dyn Control, opts: &HeadlessOptions) -> Report {
    let mut model = Model::new();
    let mut notices = Vec::new();
    let mut ended = None;
    let deadline = Instant::now() + opts.timeout;
    let mut wait = |model: &mut Model,
                    sweep: &mut Option<Sweep>,
                    control: &mut dyn Control,
                    done: &dyn Fn(&Model, &Option<Sweep>) -> bool|
     -> Option<String> {
        while !done(model, sweep) {
            let left = deadline.saturating_duration_since(Instant::now());
            match events.recv_timeout(left) {
                Ok(ev) => match take_event(ev, model, sweep, control) {
                    Left::Frame => {}
                    Left::Reply(r) if r.starts_with("error:") => notices.push(r),
                    Left::Reply(_) => {}
                    Left::Notice(n) => notices.push(n),
                    Left::Ended(why) => return Some(why),
                },
                Err(RecvTimeoutError::Timeout) => {
                    return Some(format!(
                        "timed out after {:.0} s",
                        opts.timeout.as_secs_f64()
                    ));
                }
                Err(RecvTimeoutError::Disconnected) => return Some("the source stopped".into()),
            }
        }
        None
    };
    let mut none = None;
    let want = opts.frames.max(1);
    if let Some(why) = wait(&mut model, &mut none, control, &|m, _| {
        m.window().len() >= want
    }) {
        ended = Some(why);
    }
    let top = control.top_level();
    let base = Capture::of(&model, &control.describe(), top, &[]);
    let mut sweep_report = None;
    if let (Some((per_step, counts)), None) = (&opts.sweep, &ended)
        && let Some(f) = model.selected()
    {
        let mut s = Some(Sweep::from_frame(f, control, counts, *per_step));
        if let Some(sw) = s.as_mut() {
            sw.next(control);
        }
        if let Some(why) = wait(&mut model, &mut s, control, &|_, s| {
            s.as_ref().is_none_or(Sweep::done)
        }) {
            ended = Some(why);
        }
        sweep_report = s.map(|s| SweepReport {
            best: s.best().cloned(),
            balanced_level: s.balanced(),
            rows: s.rows,
            skipped: s.skipped,
        });
    }
    let fps = base.median("frame");
    Report {
        source: base.source,
        bottleneck: base.verdict.as_ref().map(|v| v.label.clone()),
        verdict: base.verdict,
        config: base.config,
        frames: base.frames.len(),
        fps: if fps > 0.0 { 1000.0 / fps } else { 0.0 },
        stats: base.stats,
        cells_per_ray: base.cells_per_ray,
        sweep: sweep_report,
        notices,
        ended,
    }
}
