//! `Recorder`: the per-frame stage times every summary is made of.

use super::{FrameStats, Observer, StageError, Variant};

/// Per-frame stage times and the last frame's ray counts: what every command's summary is
/// made of.
#[derive(Clone, Debug, Default)]
pub struct Recorder {
    /// Distance-stage ms per frame.
    pub distance: Vec<f64>,
    /// Cast-stage ms per frame.
    pub cast: Vec<f64>,
    /// Display-stage ms per frame.
    pub display: Vec<f64>,
    /// Interval between displays, ms.
    pub interval: Vec<f64>,
    /// Distance start to display end, ms.
    pub latency: Vec<f64>,
    /// Rays of the last frame.
    pub rays: u64,
    /// Hits of the last frame.
    pub hits: u64,
    /// Cells walked in the last frame.
    pub cells: u64,
    /// Pixels of the last frame whose nearest hit is an object.
    pub object_hits: u64,
    /// The last frame's primary rays' work in the objects' BVH.
    pub object_work: hc_scene::BvhStats,
    /// The last frame's shadow rays' work there.
    pub object_shadow_work: hc_scene::BvhStats,
    /// Bytes of the pack resident after each frame's distance stage (`--resident`).
    pub resident: Vec<u64>,
    /// Pages each frame's prefetch asked for, and its ms (`--prefetch`).
    pub prefetch: Vec<(u64, f64)>,
    /// The distance source that served each frame (`none` for a method without one).
    pub sources: Vec<&'static str>,
    /// Per frame, the `tiles` source's rasterization in the cast jobs: CPU ms summed over
    /// the tiles (0 for the other sources, whose time is the distance stage's).
    pub tile_starts: Vec<f64>,
}

impl Recorder {
    /// Cells a ray in the last frame.
    pub fn cells_per_ray(&self) -> f64 {
        if self.rays > 0 {
            self.cells as f64 / self.rays as f64
        } else {
            0.0
        }
    }

    /// The frames the medians are taken over: all but the first when there are three or more
    /// (it pays for first-use uploads and cold caches).
    pub fn steady(&self) -> std::ops::RangeFrom<usize> {
        usize::from(self.cast.len() >= 3)..
    }

    /// Frames each distance source served, by name.
    pub fn source_counts(&self) -> std::collections::BTreeMap<&'static str, u64> {
        let mut m = std::collections::BTreeMap::new();
        for s in &self.sources {
            *m.entry(*s).or_insert(0) += 1;
        }
        m
    }
}

impl Observer for Recorder {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        let t = st.timings;
        self.distance.push(t.distance.ms());
        self.cast.push(t.cast.ms());
        self.display.push(t.display.ms());
        self.interval.push(st.interval_ns as f64 * 1e-6);
        self.latency
            .push(t.display.end_ns.saturating_sub(t.distance.start_ns) as f64 * 1e-6);
        let sum = st.totals();
        self.sources.push(st.distance_source);
        self.tile_starts.push(sum.start_nanos as f64 * 1e-6);
        (self.rays, self.hits, self.cells) = (sum.rays, sum.hits, sum.work.cells);
        (self.object_hits, self.object_work, self.object_shadow_work) =
            (sum.object_hits, sum.object_work, sum.object_shadow_work);
        if let Some(r) = t.detail.resident_bytes {
            self.resident.push(r);
        }
        if t.detail.prefetch_pages > 0 {
            self.prefetch
                .push((t.detail.prefetch_pages, t.detail.prefetch_ns as f64 * 1e-6));
        }
        Ok(())
    }
}

/// The variant's name on the command line.
pub fn variant_name(v: Variant) -> &'static str {
    match v {
        Variant::TwoPass => "two-pass",
        Variant::SinglePass => "single-pass",
    }
}
