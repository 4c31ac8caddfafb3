//! The stats stream's data: per frame, every stage's time and idle time, the tile timings,
//! and which stage bounds the frame rate; and the one median every command reports. The
//! observers that consume it are in `observers.rs`.

use serde::{Deserialize, Serialize};

use crate::view::{Changes, View};
use crate::workspace::{StageTimings, TileBuf, Workspace};
use hc_jobs::JobLog;

/// A stage of the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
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
    /// The device the distance stage ran on and whether it is a CPU implementation.
    pub device: Option<(&'a str, bool)>,
    /// The render profile's name, as the cast stage said.
    pub profile_name: Option<&'a str>,
}

impl<'a> FrameStats<'a> {
    /// Statistics of a finished workspace.
    pub fn of(
        ws: &'a Workspace,
        pipelined: bool,
        interval_ns: u64,
        distance_source: &'static str,
        device: Option<(&'a str, bool)>,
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
            device,
            profile_name: ws.profile_name.as_deref(),
        }
    }

    /// Sums of the frame's tile statistics (rays, hits, cells, tests, effects, time).
    pub fn totals(&self) -> hc_cast::TileStats {
        crate::workspace::sum_tiles(self.tiles)
    }

    /// The stage that bounds the frame rate ([`bound_of`] on this frame's times).
    pub fn bound(&self) -> Stage {
        let t = self.timings;
        bound_of(t.distance.ms(), t.cast.ms(), t.display.ms(), self.pipelined)
    }
}

/// The stage that bounds the frame rate, given each stage's time. Pipelined, the distance and
/// display stages share the GPU/display thread and the cast stage runs beside it, so a frame
/// takes the longer of cast and distance + display; run one after the other, the longest
/// stage. The one rule for single frames (the stream's `bound`) and for a profiler's medians.
pub fn bound_of(distance: f64, cast: f64, display: f64, pipelined: bool) -> Stage {
    let gpu_side = if distance >= display {
        Stage::Distance
    } else {
        Stage::Display
    };
    let cast_bound = if pipelined {
        cast >= distance + display
    } else {
        cast >= distance.max(display)
    };
    if cast_bound { Stage::Cast } else { gpu_side }
}

/// The median of `v`: the middle value, or the mean of the middle two for an even count; 0
/// when empty. The one median of every command's report (render, bench, view, profile).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => 0.0,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// The `p`-th percentile of `v` (0..=100), nearest rank: the smallest value with at least
/// `p`% of the series at or below it; 0 when empty. `percentile(v, 99.0)` is a p99.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return 0.0;
    }
    let rank = ((p.clamp(0.0, 100.0) / 100.0) * s.len() as f64).ceil() as usize;
    s[rank.clamp(1, s.len()) - 1]
}

/// Minimum, median and maximum of a series (0 each when empty).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Smallest value.
    pub min: f64,
    /// [`median`].
    pub median: f64,
    /// Largest value.
    pub max: f64,
}

impl Summary {
    /// The summary of `v`.
    pub fn of(v: &[f64]) -> Self {
        Summary {
            min: v.iter().copied().reduce(f64::min).unwrap_or(0.0),
            median: median(v),
            max: v.iter().copied().reduce(f64::max).unwrap_or(0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Summary, median, percentile};

    #[test]
    fn median_of_odd_even_and_empty_series() {
        assert_eq!(median(&[]), 0.0);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        let s = Summary::of(&[5.0, -1.0, 2.0, 7.0]);
        assert_eq!((s.min, s.median, s.max), (-1.0, 3.5, 7.0));
        let v: Vec<f64> = (1..=200).map(f64::from).collect();
        assert_eq!(percentile(&v, 99.0), 198.0);
        assert_eq!(percentile(&v, 100.0), 200.0);
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&[], 50.0), 0.0);
        assert_eq!(percentile(&[4.0, 1.0, 3.0], 50.0), 3.0);
    }
}
