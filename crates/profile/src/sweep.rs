//! What to change: measure a few bounding levels (and, in the profiler's own pipeline, thread
//! counts) on the same frames and name the best and the one that balances the stages.
//!
//! A hill climb over levels: the starting level, its two neighbours, then on in the better
//! direction while frames get faster. Finer levels cost the distance stage more triangles and
//! save the casters cells; past the balance point one side waits for the other, so frames per
//! second rise to one peak and fall (measured; a plateau stops the climb early). Each step
//! rewinds the camera path where it can, skips the frames still in flight from the step before,
//! then takes a fixed number of frames; the thread counts are tried at the best level.
//! The sweep is driven by frames as they arrive, so the live view and `--headless` share it.

use std::collections::VecDeque;

use hc_pipeline::{FrameRecord, Stage, bound_of, median};
use serde::{Deserialize, Serialize};

use crate::feed::{Command, Control, Event};
use crate::model::{Model, Series, cells_per_ray, median_of};

/// Frames skipped after a step's commands (those in flight: the ring holds three).
const SETTLE: usize = 3;

/// One measured configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Bounding level.
    pub level: usize,
    /// Casting threads.
    pub threads: usize,
    /// Median distance-stage time (ms).
    pub distance_ms: f64,
    /// Median cast time (ms).
    pub cast_ms: f64,
    /// Median display time (ms).
    pub display_ms: f64,
    /// Cells visited per primary ray, over the step.
    pub cells_per_ray: f64,
    /// Frames per second: 1000 / the median interval.
    pub fps: f64,
    /// Triangles the distance stage drew (median).
    pub triangles: u64,
    /// The bounding stage of the medians.
    pub bound: Stage,
    /// Frames measured.
    pub frames: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Levels,
    Threads,
    Done,
}

/// A sweep in progress (or done).
#[derive(Debug)]
pub struct Sweep {
    /// Measured rows, in the order measured.
    pub rows: Vec<SweepRow>,
    /// Steps that could not be measured, and why.
    pub skipped: Vec<String>,
    queue: VecDeque<(usize, usize)>,
    current: Option<(usize, usize)>,
    seen: usize,
    got: Vec<FrameRecord>,
    per_step: usize,
    top: Option<usize>,
    threads: Vec<usize>,
    phase: Phase,
    rewind: bool,
    start_threads: usize,
}

impl Sweep {
    /// A sweep from `level` with the frames' current `threads`, `per_step` frames a step;
    /// `top` is the coarsest level where known; `thread_counts` are tried at the best level
    /// (empty: none; the source must own its pipeline).
    pub fn new(
        level: usize,
        threads: usize,
        top: Option<usize>,
        thread_counts: Vec<usize>,
        per_step: usize,
        rewind: bool,
    ) -> Sweep {
        let mut queue = VecDeque::new();
        for l in [level, level.saturating_sub(1), level + 1] {
            if l >= 1 && top.is_none_or(|t| l <= t) && !queue.contains(&(l, threads)) {
                queue.push_back((l, threads));
            }
        }
        Sweep {
            rows: Vec::new(),
            skipped: Vec::new(),
            queue,
            current: None,
            seen: 0,
            got: Vec::new(),
            per_step: per_step.max(1),
            top,
            threads: thread_counts,
            phase: Phase::Levels,
            rewind,
            start_threads: threads,
        }
    }

    /// A sweep from the configuration of frame `f`, as far as `ctl` can change it: thread
    /// counts and rewinding only where it owns the pipeline.
    pub fn from_frame(
        f: &FrameRecord,
        ctl: &dyn Control,
        thread_counts: &[usize],
        per_step: usize,
    ) -> Sweep {
        let own = ctl.owns_pipeline();
        Sweep::new(
            f.level,
            f.workers.len(),
            ctl.top_level(),
            if own {
                thread_counts.to_vec()
            } else {
                Vec::new()
            },
            per_step,
            own,
        )
    }

    /// Whether every step is done.
    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// A line saying where the sweep is.
    pub fn progress(&self) -> String {
        match (self.phase, self.current) {
            (Phase::Done, _) => format!("sweep done: {} configurations", self.rows.len()),
            (_, Some((l, t))) => format!(
                "sweep: level {l}, {t} threads: {}/{} frames ({} measured)",
                self.got.len(),
                self.per_step,
                self.rows.len()
            ),
            (_, None) => "sweep: starting".into(),
        }
    }

    /// Sends the next step's commands (call once to start, then after each step).
    pub fn next(&mut self, ctl: &mut dyn Control) {
        loop {
            let Some((l, t)) = self.queue.pop_front().or_else(|| self.plan_more()) else {
                self.finish(ctl);
                return;
            };
            self.current = Some((l, t));
            self.seen = 0;
            self.got.clear();
            let mut cmds = vec![Command::Level(l)];
            if !self.threads.is_empty() {
                cmds.push(Command::Threads(t));
            }
            if self.rewind {
                cmds.push(Command::Rewind);
            }
            match cmds.iter().try_for_each(|c| ctl.send(c).map(|_| ())) {
                Ok(()) => return,
                Err(e) => self.skip(format!("level {l}, {t} threads: {e}")),
            }
        }
    }

    /// A step's command was refused (an `error:` reply from an attached viewer).
    pub fn refused(&mut self, why: &str, ctl: &mut dyn Control) {
        if let Some((l, t)) = self.current.take() {
            self.skip(format!("level {l}, {t} threads: {why}"));
            self.next(ctl);
        }
    }

    fn skip(&mut self, why: String) {
        self.skipped.push(why);
        self.current = None;
    }

    /// Takes a frame; moves on when the step has its frames.
    pub fn frame(&mut self, f: &FrameRecord, ctl: &mut dyn Control) {
        let Some((l, t)) = self.current else {
            return;
        };
        if f.level != l || f.workers.len() != t {
            return;
        }
        self.seen += 1;
        if self.seen <= SETTLE {
            return;
        }
        self.got.push(f.clone());
        if self.got.len() >= self.per_step {
            self.rows.push(row_of(l, t, &self.got));
            self.next(ctl);
        }
    }

    /// More steps once the queue is empty: on in the better direction while it improves,
    /// then the thread counts at the best level.
    fn plan_more(&mut self) -> Option<(usize, usize)> {
        if self.phase == Phase::Levels {
            let t = self.start_threads;
            let at_t: Vec<&SweepRow> = self.rows.iter().filter(|r| r.threads == t).collect();
            if let Some(best) = at_t.iter().max_by(|a, b| a.fps.total_cmp(&b.fps)) {
                let measured = |l: usize| at_t.iter().any(|r| r.level == l);
                let tried = |l: usize| {
                    measured(l)
                        || self
                            .skipped
                            .iter()
                            .any(|s| s.starts_with(&format!("level {l},")))
                };
                for l in [best.level.saturating_sub(1), best.level + 1] {
                    if l >= 1 && self.top.is_none_or(|top| l <= top) && !tried(l) {
                        return Some((l, t));
                    }
                }
            }
            self.phase = Phase::Threads;
            let best = self.best().map(|r| r.level)?;
            let counts: Vec<usize> = self.threads.clone();
            for n in counts {
                if n != t && !self.queue.contains(&(best, n)) {
                    self.queue.push_back((best, n));
                }
            }
            return self.queue.pop_front();
        }
        None
    }

    /// Leaves the frames at the best configuration.
    fn finish(&mut self, ctl: &mut dyn Control) {
        self.phase = Phase::Done;
        self.current = None;
        if let Some(b) = self.best().cloned() {
            let _ = ctl.send(&Command::Level(b.level));
            if self.threads.len() > 1 || b.threads != self.start_threads {
                let _ = ctl.send(&Command::Threads(b.threads));
            }
        }
    }

    /// The fastest row.
    pub fn best(&self) -> Option<&SweepRow> {
        self.rows.iter().max_by(|a, b| a.fps.total_cmp(&b.fps))
    }

    /// The level whose stages are closest to balanced (cast against distance + display, at
    /// the starting thread count).
    pub fn balanced(&self) -> Option<usize> {
        self.rows
            .iter()
            .filter(|r| r.threads == self.start_threads)
            .min_by(|a, b| imbalance(a).total_cmp(&imbalance(b)))
            .map(|r| r.level)
    }
}

/// What an event leaves to say once its frame has gone to the model and the sweep.
pub(crate) enum Left {
    /// A frame was taken.
    Frame,
    /// A command's answer (an `error:` one has also refused a sweep's step).
    Reply(String),
    /// A notice of the source.
    Notice(String),
    /// The source ended.
    Ended(String),
}

/// Hands one event to the model and the running sweep: the one way the live view and
/// `--headless` take a source's events.
pub(crate) fn take_event(
    ev: Event,
    model: &mut Model,
    sweep: &mut Option<Sweep>,
    ctl: &mut dyn Control,
) -> Left {
    match ev {
        Event::Frame(f) => {
            if let Some(s) = sweep.as_mut() {
                s.frame(&f, ctl);
            }
            model.push(*f);
            Left::Frame
        }
        Event::Reply(r) => {
            if r.starts_with("error:")
                && let Some(s) = sweep.as_mut()
            {
                s.refused(&r, ctl);
            }
            Left::Reply(r)
        }
        Event::Notice(n) => Left::Notice(n),
        Event::Ended(why) => Left::Ended(why),
    }
}

fn imbalance(r: &SweepRow) -> f64 {
    let gpu = r.distance_ms + r.display_ms;
    (r.cast_ms - gpu).abs() / r.cast_ms.max(gpu).max(1e-9)
}

fn row_of(level: usize, threads: usize, got: &[FrameRecord]) -> SweepRow {
    let m = |s: Series| median_of(got, s);
    let (d, c, s) = (m(Series::Distance), m(Series::Cast), m(Series::Display));
    let interval = m(Series::Interval);
    SweepRow {
        level,
        threads,
        distance_ms: d,
        cast_ms: c,
        display_ms: s,
        cells_per_ray: cells_per_ray(got),
        fps: if interval > 0.0 {
            1000.0 / interval
        } else {
            0.0
        },
        triangles: median(&got.iter().map(|f| f.triangles as f64).collect::<Vec<_>>()) as u64,
        bound: bound_of(d, c, s, got.first().is_none_or(|f| f.pipelined)),
        frames: got.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::Sweep;
    use crate::feed::{Command, Control};
    use crate::synthetic::frame;

    /// A fake pipeline: level L casts in 10 L ms and draws distances in 80 / L ms, so frames
    /// take max(10 L, 80 / L): fastest at level 3 (30 ms), which also balances best.
    struct Fake {
        level: usize,
        threads: usize,
        sent: Vec<Command>,
    }
    impl Control for Fake {
        fn send(&mut self, cmd: &Command) -> Result<Option<String>, crate::ControlError> {
            match cmd {
                Command::Level(l) if *l > 6 => {
                    return Err(
                        hc_session::LiveCommandError::LevelRange { level: *l, top: 6 }.into(),
                    );
                }
                Command::Level(l) => self.level = *l,
                Command::Threads(t) => self.threads = *t,
                _ => {}
            }
            self.sent.push(cmd.clone());
            Ok(None)
        }
        fn profiles(&self) -> Vec<String> {
            Vec::new()
        }
        fn top_level(&self) -> Option<usize> {
            None
        }
        fn describe(&self) -> String {
            "fake".into()
        }
    }

    /// Feeds the fake's frames to the sweep until it is done (at most 1000).
    fn drive(s: &mut Sweep, ctl: &mut Fake) {
        s.next(ctl);
        let mut k = 0;
        while !s.done() && k < 1000 {
            let f = frame_of(k, ctl.level, ctl.threads);
            s.frame(&f, ctl);
            k += 1;
        }
    }

    fn frame_of(k: u64, level: usize, threads: usize) -> hc_pipeline::FrameRecord {
        let l = level as f64;
        let cast = 10.0 * l * if threads == 1 { 1.8 } else { 1.0 };
        let mut f = frame(k, 80.0 / l, cast, 0.0);
        f.level = level;
        f.workers.truncate(threads);
        f
    }

    #[test]
    fn the_climb_finds_the_fastest_level_and_the_balance() {
        let mut ctl = Fake {
            level: 1,
            threads: 2,
            sent: Vec::new(),
        };
        let mut s = Sweep::new(1, 2, None, vec![1, 2], 5, true);
        drive(&mut s, &mut ctl);
        assert!(s.done(), "{}", s.progress());
        let levels: Vec<(usize, usize)> = s.rows.iter().map(|r| (r.level, r.threads)).collect();
        // 1 (start), 2 (its coarser neighbour), on to 3 and 4 (slower: stop), then one thread
        // at level 3.
        assert_eq!(levels, [(1, 2), (2, 2), (3, 2), (4, 2), (3, 1)]);
        let best = s.best().unwrap();
        assert_eq!((best.level, best.threads), (3, 2));
        assert!((best.fps - 1000.0 / 30.0).abs() < 1e-6, "{}", best.fps);
        assert_eq!(s.balanced(), Some(3));
        assert_eq!(s.rows[0].frames, 5);
        // Left at the best configuration.
        assert_eq!((ctl.level, ctl.threads), (3, 2));
        assert!(ctl.sent.contains(&Command::Rewind));
    }

    #[test]
    fn a_refused_level_is_skipped_and_named() {
        let mut ctl = Fake {
            level: 6,
            threads: 2,
            sent: Vec::new(),
        };
        let mut s = Sweep::new(6, 2, None, vec![], 3, false);
        drive(&mut s, &mut ctl);
        assert!(s.done());
        assert!(
            s.skipped.iter().any(|m| m.contains("level 7")),
            "{:?}",
            s.skipped
        );
        assert_eq!(s.best().map(|r| r.level), Some(3));
    }
}
