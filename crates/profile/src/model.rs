//! The statistics model: the last frames of a stream (whatever its source), a cursor that
//! pauses and scrubs through them, and per-stage statistics over the frames that share the
//! selected frame's configuration.

use std::collections::VecDeque;

use hc_pipeline::{FrameRecord, median, percentile};
use serde::{Deserialize, Serialize};

/// Frames kept for scrubbing back.
pub const HISTORY: usize = 600;
/// Frames a statistic covers at most (the latest of one configuration).
pub const WINDOW: usize = 120;
/// Frames after a pipeline start whose times include its filling (left out of statistics).
const FILL: u64 = 2;

/// The min / median / p99 / max of one series.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Smallest.
    pub min: f64,
    /// [`hc_pipeline::median`].
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl Stat {
    /// The statistic of one series over `frames`.
    pub fn over(frames: &[&FrameRecord], s: Series) -> Self {
        Stat::of(&frames.iter().map(|f| s.of(f)).collect::<Vec<_>>())
    }

    /// The statistic of `v`.
    pub fn of(v: &[f64]) -> Self {
        Stat {
            min: v.iter().copied().reduce(f64::min).unwrap_or(0.0),
            median: median(v),
            p99: percentile(v, 99.0),
            max: v.iter().copied().reduce(f64::max).unwrap_or(0.0),
        }
    }
}

/// A series of the stream, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Series {
    /// The distance stage's time.
    Distance,
    /// The cast stage's time.
    Cast,
    /// The display stage's time.
    Display,
    /// Frame to frame.
    Interval,
    /// The cast stage's wait for frames.
    CastIdle,
    /// The GPU/display thread's wait for cast frames.
    GpuIdle,
}

impl Series {
    /// The stage series, in table order.
    pub const ALL: [Series; 6] = [
        Series::Distance,
        Series::Cast,
        Series::Display,
        Series::Interval,
        Series::CastIdle,
        Series::GpuIdle,
    ];

    /// Its value in a frame, milliseconds.
    pub fn of(self, f: &FrameRecord) -> f64 {
        match self {
            Series::Distance => f.distance_ms,
            Series::Cast => f.cast_ms,
            Series::Display => f.display_ms,
            Series::Interval => f.interval_ms,
            Series::CastIdle => f.cast_idle_ms,
            Series::GpuIdle => f.gpu_thread_idle_ms,
        }
    }

    /// Its label.
    pub fn label(self) -> &'static str {
        match self {
            Series::Distance => "distance",
            Series::Cast => "cast",
            Series::Display => "display",
            Series::Interval => "frame",
            Series::CastIdle => "cast idle",
            Series::GpuIdle => "gpu idle",
        }
    }
}

/// What a frame was rendered with: frames with the same key are comparable.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Config {
    /// Method.
    pub method: String,
    /// Bounding level.
    pub level: usize,
    /// Profile index.
    pub profile: u8,
    /// Image size.
    pub size: [u32; 2],
    /// Distance source.
    pub source: String,
    /// Casting threads.
    pub threads: usize,
    /// Effects.
    pub effects: Vec<String>,
}

/// Whether two frames were made with the same configuration ([`Config`], compared in place).
/// Frames whose volume `--level auto` chose are one configuration whatever it chose (method,
/// volume and distance source are its choice, not the user's).
pub fn same_config(a: &FrameRecord, b: &FrameRecord) -> bool {
    let chosen = a.auto && b.auto
        || (!a.auto
            && !b.auto
            && a.method == b.method
            && a.level == b.level
            && a.volume == b.volume
            && a.distance_source == b.distance_source);
    chosen
        && a.profile == b.profile
        && a.size == b.size
        && a.workers.len() == b.workers.len()
        && a.effects == b.effects
}

/// The median of one series over `frames`.
pub fn median_of<'a>(frames: impl IntoIterator<Item = &'a FrameRecord>, s: Series) -> f64 {
    median(&frames.into_iter().map(|f| s.of(f)).collect::<Vec<_>>())
}

/// Cells visited per primary ray over `frames` (0 without rays).
pub fn cells_per_ray<'a>(frames: impl IntoIterator<Item = &'a FrameRecord>) -> f64 {
    let (cells, rays) = frames
        .into_iter()
        .fold((0u64, 0u64), |(c, r), f| (c + f.cells, r + f.rays));
    if rays == 0 {
        0.0
    } else {
        cells as f64 / rays as f64
    }
}

impl Config {
    /// A frame's configuration.
    /// Frames of `--level auto` are one configuration (level 0 here), named by the method and
    /// source of the frame at hand.
    pub fn of(f: &FrameRecord) -> Self {
        Config {
            method: f.method.clone(),
            level: if f.auto { 0 } else { f.level },
            profile: f.profile,
            size: f.size,
            source: f.distance_source.clone(),
            threads: f.workers.len(),
            effects: f.effects.clone(),
        }
    }
}

/// The frames of a stream that the panes look at.
#[derive(Clone, Debug, Default)]
pub struct Model {
    frames: VecDeque<FrameRecord>,
    /// While paused, the selected frame's index into the history (else the latest).
    cursor: Option<usize>,
    /// Frames received since the start (or reset).
    pub received: u64,
    /// Frames that arrived while paused (not kept).
    pub missed: u64,
}

impl Model {
    /// An empty model.
    pub fn new() -> Self {
        Model::default()
    }

    /// Takes a frame (kept unless paused).
    pub fn push(&mut self, f: FrameRecord) {
        self.received += 1;
        if self.cursor.is_some() {
            self.missed += 1;
            return;
        }
        if self.frames.len() == HISTORY {
            self.frames.pop_front();
        }
        self.frames.push_back(f);
    }

    /// Forgets every frame.
    pub fn reset(&mut self) {
        *self = Model {
            cursor: self.cursor.map(|_| 0),
            ..Model::default()
        };
    }

    /// Whether new frames are being left out (scrubbing).
    pub fn paused(&self) -> bool {
        self.cursor.is_some()
    }

    /// Pauses at the latest frame, or goes live again.
    pub fn toggle_pause(&mut self) {
        self.cursor = match self.cursor {
            Some(_) => None,
            None => Some(self.frames.len().saturating_sub(1)),
        };
    }

    /// Moves the selection `by` frames (pausing first); clamped to the history.
    pub fn scrub(&mut self, by: isize) {
        let last = self.frames.len().saturating_sub(1);
        let at = self.cursor.unwrap_or(last) as isize + by;
        self.cursor = Some(at.clamp(0, last as isize) as usize);
    }

    /// Selects the frame with the longest interval in the history (a spike), pausing.
    pub fn jump_to_spike(&mut self) {
        let worst = self
            .frames
            .iter()
            .enumerate()
            .filter(|(_, f)| f.frame >= FILL)
            .max_by(|a, b| a.1.interval_ms.total_cmp(&b.1.interval_ms))
            .map(|(i, _)| i);
        if let Some(i) = worst {
            self.cursor = Some(i);
        }
    }

    /// Every frame kept, oldest first.
    pub fn frames(&self) -> &VecDeque<FrameRecord> {
        &self.frames
    }

    /// The selected frame's index (the latest when live).
    pub fn selected_index(&self) -> Option<usize> {
        if self.frames.is_empty() {
            None
        } else {
            Some(self.cursor.unwrap_or(self.frames.len() - 1))
        }
    }

    /// The selected frame.
    pub fn selected(&self) -> Option<&FrameRecord> {
        self.selected_index().map(|i| &self.frames[i])
    }

    /// The frames up to the selected one, newest last.
    pub fn up_to_selected(&self) -> impl DoubleEndedIterator<Item = &FrameRecord> {
        let n = self.selected_index().map_or(0, |i| i + 1);
        self.frames.range(..n)
    }

    /// The statistics window: up to [`WINDOW`] frames ending at the selected one with its
    /// configuration, past the pipeline's filling, oldest first.
    pub fn window(&self) -> Vec<&FrameRecord> {
        let Some(sel) = self.selected() else {
            return Vec::new();
        };
        let mut w: Vec<&FrameRecord> = self
            .up_to_selected()
            .rev()
            .take_while(|f| same_config(f, sel))
            .filter(|f| f.frame >= FILL)
            .take(WINDOW)
            .collect();
        if w.is_empty() {
            w.push(sel); // the first frames of a run: better than nothing
        }
        w.reverse();
        w
    }

    /// The statistic of one series over the window.
    pub fn stat(&self, s: Series) -> Stat {
        Stat::over(&self.window(), s)
    }
}

#[cfg(test)]
mod tests {
    use super::{Config, Model, Series};
    use crate::synthetic::frame;

    #[test]
    fn scrubbing_pauses_and_keeps_the_history_still() {
        let mut m = Model::new();
        for k in 0..10 {
            m.push(frame(k, 10.0, 40.0 + k as f64, 1.0));
        }
        assert_eq!(m.selected().map(|f| f.frame), Some(9));
        m.scrub(-3);
        assert!(m.paused());
        assert_eq!(m.selected().map(|f| f.frame), Some(6));
        m.push(frame(10, 10.0, 40.0, 1.0));
        assert_eq!((m.frames().len(), m.missed), (10, 1));
        m.scrub(-100);
        assert_eq!(m.selected().map(|f| f.frame), Some(0));
        m.jump_to_spike();
        assert_eq!(m.selected().map(|f| f.frame), Some(9));
        m.toggle_pause();
        assert!(!m.paused());
        m.push(frame(11, 10.0, 40.0, 1.0));
        assert_eq!(m.selected().map(|f| f.frame), Some(11));
    }

    #[test]
    fn a_stat_is_min_median_p99_max() {
        let mut m = Model::new();
        for k in 0..102 {
            // Frames 2..=101 cast in 1..=100 ms (frames 0 and 1 fill the pipeline).
            m.push(frame(k, 1.0, k.saturating_sub(1).max(1) as f64, 0.0));
        }
        let s = m.stat(Series::Cast);
        assert_eq!((s.min, s.median, s.p99, s.max), (1.0, 50.5, 99.0, 100.0));
    }

    #[test]
    fn same_config_agrees_with_config() {
        let a = frame(3, 1.0, 2.0, 0.0);
        let mut b = frame(4, 5.0, 6.0, 0.0);
        assert!(super::same_config(&a, &b) && Config::of(&a) == Config::of(&b));
        b.effects.pop();
        assert!(!super::same_config(&a, &b) && Config::of(&a) != Config::of(&b));
    }

    #[test]
    fn statistics_cover_one_configuration_past_the_fill() {
        let mut m = Model::new();
        for k in 0..6 {
            m.push(frame(k, 10.0, 50.0, 1.0));
        }
        let mut f = frame(6, 10.0, 20.0, 1.0);
        f.level = 3;
        m.push(f.clone());
        f.frame = 7;
        m.push(f);
        // The window is the two level-3 frames only.
        assert_eq!(m.window().len(), 2);
        assert_eq!(m.stat(Series::Cast).median, 20.0);
        m.scrub(-2);
        // Back at frame 5: the level-1 frames 2..=5 (0 and 1 filled the pipeline).
        assert_eq!(m.window().len(), 4);
        assert_eq!(m.stat(Series::Cast).max, 50.0);
    }
}
