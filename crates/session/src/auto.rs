//! `--level auto` (issue 15, item 3): the triangle budget of each frame's bounding volume,
//! chosen from the stage times measured on the frames before it.
//!
//! The budgets form a ladder, cheapest distance stage first: no distance stage at all (the
//! frame cast by `quadtree` from the eye: on a CPU implementation of Vulkan the distance stage
//! takes the casters' cores, and on a small field its start saves them less than it costs),
//! then the volumes of the session's kind from the coarsest to the finest (pyramid levels, the
//! pack's TINs, or the chunks' threshold steps). A finer rung costs the distance stage more
//! triangles and saves the casters cells; with the stages pipelined a frame costs the slower
//! of the two (as measured, on a CPU device with the contention in it), so the cost over the
//! ladder falls to one lowest rung and rises. The controller hill-climbs it:
//!
//! - it keeps, per rung, a moving average of the frames' cost (the larger of the distance and
//!   cast stages' times pipelined, their sum one after the other), each rung's first frame
//!   left out (it uploads the rung's mesh);
//! - every so often it *probes* a neighbour rung for [`PROBE_FRAMES`] frames: the finer one
//!   when the cast stage is the slower, the coarser one when the distance stage is (the
//!   other way when that direction lost last time);
//! - it moves to the probed rung only when the probe's median cost beats the current rung's
//!   average by [`HYSTERESIS`] (so it never flips between two rungs of nearly equal cost), and
//!   probes the same direction again soon; a probe that loses is followed soon by one the other
//!   way, and when both have lost the wait before the next doubles (up to [`MAX_PERIOD`]
//!   frames), which bounds what probing costs once it has settled.
//!
//! Frames come back from the pipeline a few frames after they were issued; the controller
//! keys every measurement by the rung the frame was issued with, so the delay only slows it.

use hc_cast::{BoundKind, Method};
use hc_pipeline::View;

/// Frames a probe measures (their median is its cost).
pub const PROBE_FRAMES: usize = 2;
/// A probe must be this much cheaper than the current rung for a move.
pub const HYSTERESIS: f64 = 0.10;
/// Frames between probes after a move (and at the start).
pub const BASE_PERIOD: u64 = 6;
/// The longest wait between probes (losing probes double the wait up to this).
pub const MAX_PERIOD: u64 = 64;
/// Weight of a new frame in a rung's moving average.
const ALPHA: f64 = 0.3;

/// One budget of the ladder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rung {
    /// The method frames of this rung are cast with.
    pub method: Method,
    /// The volume's kind and number (unused without a distance stage).
    pub bound: BoundKind,
    /// The level, TIN number or chunk threshold step.
    pub level: usize,
}

impl Rung {
    /// Says the rung for a summary: "no distance stage (quadtree)", "level 4", "chunks at 4 px".
    pub fn describe(&self) -> String {
        if self.method.needs_distance() {
            hc_cast::BoundSel {
                kind: self.bound,
                level: self.level,
            }
            .to_string()
        } else {
            format!("no distance stage ({})", self.method.name())
        }
    }
}

/// What a frame costs the controllers: the slower stage when the stages overlap (pipelined),
/// their sum when they run one after the other.
pub(crate) fn frame_cost(distance_ms: f64, cast_ms: f64, pipelined: bool) -> f64 {
    if pipelined {
        distance_ms.max(cast_ms)
    } else {
        distance_ms + cast_ms
    }
}

/// A moving average of the frames' cost for one choice (a rung, a source).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Estimate {
    /// Moving average of the cost, ms (`None`: not measured yet).
    pub cost: Option<f64>,
    /// Frames measured (the first is left out where it sets up).
    pub seen: u64,
    /// The last frame's distance and cast stage times.
    pub last: (f64, f64),
}

impl Estimate {
    /// Counts a frame of `cost` whose stage times were `last`; the first is left out of the
    /// average where it `sets_up` (builds a pipeline or uploads a mesh). Whether it counted.
    pub fn measure(&mut self, cost: f64, last: (f64, f64), sets_up: bool) -> bool {
        self.seen += 1;
        self.last = last;
        if self.seen == 1 && sets_up {
            return false;
        }
        self.cost = Some(self.cost.map_or(cost, |c| c + ALPHA * (cost - c)));
        true
    }
}

/// A probe: [`PROBE_FRAMES`] frames sent to choice `at` (one more where it was never
/// measured: its first frame sets up), and the costs measured there.
#[derive(Clone, Debug)]
pub(crate) struct Probe {
    pub at: usize,
    /// Frames still to issue to the probed choice.
    to_issue: usize,
    costs: Vec<f64>,
}

impl Probe {
    pub fn new(at: usize, fresh: bool) -> Self {
        Probe {
            at,
            to_issue: PROBE_FRAMES + usize::from(fresh),
            costs: Vec::new(),
        }
    }

    /// Where the next frame goes: the probed choice while frames remain to issue, else `here`.
    pub fn issue(probe: &mut Option<Probe>, here: usize) -> usize {
        match probe {
            Some(p) if p.to_issue > 0 => {
                p.to_issue -= 1;
                p.at
            }
            _ => here,
        }
    }

    /// A counted frame of `cost` at choice `i`: the median of the probe's costs once it has
    /// [`PROBE_FRAMES`] of them at its choice.
    pub fn take(&mut self, i: usize, cost: f64) -> Option<f64> {
        if i != self.at {
            return None;
        }
        self.costs.push(cost);
        (self.costs.len() >= PROBE_FRAMES).then(|| hc_pipeline::median(&self.costs))
    }
}

/// The controller: which rung a frame gets, from what earlier frames measured.
#[derive(Clone, Debug)]
pub struct AutoLevel {
    rungs: Vec<Rung>,
    at: usize,
    est: Vec<Estimate>,
    probe: Option<Probe>,
    next_probe: u64,
    period: u64,
    /// The direction (`+1` finer, `-1` coarser) that lost the last probe, if the last lost.
    lost: Option<i8>,
    /// Moves made, as (frame issued next, rung moved to).
    pub moves: Vec<(u64, usize)>,
    issued: u64,
    /// Frames issued at each rung.
    frames: Vec<u64>,
    /// The method and kind of volume the ladder was made for.
    base: Option<(Method, BoundKind)>,
}

impl AutoLevel {
    /// A controller over `rungs` (cheapest distance stage first), starting at `start`.
    pub fn new(rungs: Vec<Rung>, start: usize) -> Self {
        let n = rungs.len();
        AutoLevel {
            at: start.min(n.saturating_sub(1)),
            est: vec![Estimate::default(); n],
            rungs,
            probe: None,
            next_probe: BASE_PERIOD,
            period: BASE_PERIOD,
            lost: None,
            moves: Vec::new(),
            issued: 0,
            frames: vec![0; n],
            base: None,
        }
    }

    /// The method and kind of volume [`AutoLevel::ladder`] made this ladder for.
    pub fn base(&self) -> Option<(Method, BoundKind)> {
        self.base
    }

    /// Frames issued at each rung so far.
    pub fn frames(&self) -> &[u64] {
        &self.frames
    }

    /// One line for a summary: the rung now, the moves, where the frames went.
    pub fn summary(&self) -> String {
        let used: Vec<String> = self
            .frames
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .map(|(i, n)| format!("{} x{n}", self.rungs[i].describe()))
            .collect();
        format!(
            "auto: {} now, {} moves over {} budgets; frames: {}",
            self.current().describe(),
            self.moves.len(),
            self.rungs.len(),
            used.join(", ")
        )
    }

    /// The ladder for a session: no distance stage (`quadtree`) where `method` has one to
    /// skip, then `volumes` (the caller's order: the coarsest first), starting at `start` (or
    /// the finest when it is not among them).
    pub fn ladder(
        method: Method,
        volumes: &[(BoundKind, usize)],
        start: (BoundKind, usize),
    ) -> Self {
        let mut rungs = Vec::new();
        if method.needs_distance() {
            rungs.push(Rung {
                method: Method::Quadtree,
                bound: start.0,
                level: start.1,
            });
        }
        rungs.extend(volumes.iter().map(|&(bound, level)| Rung {
            method,
            bound,
            level,
        }));
        let at = rungs
            .iter()
            .position(|r| r.method == method && (r.bound, r.level) == start)
            .unwrap_or(rungs.len().saturating_sub(1));
        let mut a = AutoLevel::new(rungs, at);
        a.base = Some((method, start.0));
        a
    }

    /// The ladder.
    pub fn rungs(&self) -> &[Rung] {
        &self.rungs
    }

    /// The rung frames get when not probing.
    pub fn current(&self) -> Rung {
        self.rungs[self.at]
    }

    /// The rung for the next frame issued.
    pub fn next_rung(&mut self) -> Rung {
        self.issued += 1;
        if self.probe.is_none() && self.issued >= self.next_probe && self.rungs.len() > 1 {
            self.start_probe();
        }
        let i = Probe::issue(&mut self.probe, self.at);
        self.frames[i] += 1;
        self.rungs[i]
    }

    /// Applies [`AutoLevel::next_rung`] to `view`, marked as chosen automatically: its
    /// volume, and `quadtree` instead of its method on the rung without a distance stage. A
    /// view whose method has no distance stage to tune is left as it is (a method switched by
    /// the user stays theirs; the distance rungs take whichever distance method the view has).
    pub fn apply(&mut self, view: &mut View) {
        if !view.method.needs_distance() || view.method == Method::Oracle {
            return;
        }
        let r = self.next_rung();
        if !r.method.needs_distance() {
            view.method = r.method;
        }
        view.bound = r.bound;
        view.level = r.level;
        view.auto = true;
    }

    /// [`AutoLevel::apply`] at the current rung, without counting the frame toward a probe
    /// (a frame another controller sent here to measure this ladder as it stands).
    pub fn apply_current(&mut self, view: &mut View) {
        if !view.method.needs_distance() || view.method == Method::Oracle {
            return;
        }
        let r = self.current();
        self.frames[self.at] += 1;
        if !r.method.needs_distance() {
            view.method = r.method;
        }
        view.bound = r.bound;
        view.level = r.level;
        view.auto = true;
    }

    /// Whether the current rung has neighbours on both sides.
    fn has_both_sides(&self) -> bool {
        self.at > 0 && self.at + 1 < self.rungs.len()
    }

    fn start_probe(&mut self) {
        let (d, c) = self.est[self.at].last;
        // The slower stage says which way: a finer volume when casting is slower.
        let mut dir: i8 = if c >= d { 1 } else { -1 };
        if self.lost == Some(dir) {
            dir = -dir;
        }
        let to = self.at as i64 + i64::from(dir);
        let to = if (0..self.rungs.len() as i64).contains(&to) {
            to as usize
        } else {
            let back = self.at as i64 - i64::from(dir);
            if !(0..self.rungs.len() as i64).contains(&back) {
                return;
            }
            back as usize
        };
        // A rung never measured gets one more frame: its first uploads the mesh.
        self.probe = Some(Probe::new(to, self.est[to].seen == 0));
    }

    /// A finished frame, issued with `view`: its distance and cast stage times (ms), and
    /// whether the stages ran pipelined.
    pub fn record(&mut self, view: &View, distance_ms: f64, cast_ms: f64, pipelined: bool) {
        let needs = view.method.needs_distance();
        let Some(i) = self.rungs.iter().position(|r| {
            r.method.needs_distance() == needs
                && (!needs || (r.bound == view.bound && r.level == view.level))
        }) else {
            return;
        };
        let cost = frame_cost(distance_ms, cast_ms, pipelined);
        // A rung's first frame uploads its mesh.
        let sets_up = self.rungs[i].method.needs_distance();
        if !self.est[i].measure(cost, (distance_ms, cast_ms), sets_up) {
            return;
        }
        let Some(probe) = self.probe.as_mut().and_then(|p| p.take(i, cost)) else {
            return;
        };
        let to = i;
        self.probe = None;
        let dir: i8 = if to > self.at { 1 } else { -1 };
        let Some(here) = self.est[self.at].cost else {
            // Nothing to compare with yet: ask again later.
            self.next_probe = self.issued + BASE_PERIOD;
            return;
        };
        if probe < here * (1.0 - HYSTERESIS) {
            self.at = to;
            self.est[to].cost = Some(probe);
            self.moves.push((self.issued, to));
            self.lost = None;
            self.period = BASE_PERIOD;
            // Keep climbing this way soon.
            self.next_probe = self.issued + 2;
        } else if self.lost.is_some_and(|d| d != dir) || !self.has_both_sides() {
            // Both ways lost (or there is only one): settled for now; wait longer each time.
            self.lost = Some(dir);
            self.period = (self.period * 2).min(MAX_PERIOD);
            self.next_probe = self.issued + self.period;
        } else {
            // Try the other way soon before settling.
            self.lost = Some(dir);
            self.next_probe = self.issued + 2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ladder(n: usize) -> Vec<Rung> {
        (0..n)
            .map(|k| Rung {
                method: Method::Hybrid,
                bound: BoundKind::Chunks,
                level: n - k,
            })
            .collect()
    }

    /// A small view of rung `r`, marked auto.
    fn view(r: Rung) -> View {
        View {
            camera: hc_cast::Camera::look_at(
                glam::DVec3::new(0.0, 10.0, 0.0),
                glam::DVec3::new(10.0, 0.0, 10.0),
                45.0,
                8,
                8,
            )
            .unwrap_or_else(|| panic!("camera")),
            method: r.method,
            bound: r.bound,
            level: r.level,
            effects: hc_cast::Effects::BASIC,
            surface: hc_cast::SurfaceKind::Bilinear,
            profile: 0,
            supersample: 1,
            auto: true,
            source: None,
        }
    }

    /// A convex cost over the rungs (distance falling, cast rising; the slower one counts),
    /// drifting with the frame, with multiplicative noise.
    struct Model {
        best: f64,
        noise: u64,
    }

    impl Model {
        fn times(&mut self, rung: usize, frame: u64) -> (f64, f64) {
            self.noise ^= self.noise << 13;
            self.noise ^= self.noise >> 7;
            self.noise ^= self.noise << 17;
            let jitter = 1.0 + 0.08 * ((self.noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
            let r = rung as f64 - self.best - 0.002 * frame as f64;
            let distance = 20.0 * (1.5f64).powf(r);
            let cast = 20.0 * (1.5f64).powf(-r);
            (distance * jitter, cast * jitter)
        }
    }

    /// Frames go through a pipeline three deep: each is measured two frames after it is
    /// issued. Returns each frame's rung and the rung the controller was on when it issued it.
    fn fly(auto: &mut AutoLevel, model: &mut Model, frames: u64) -> Vec<(usize, usize)> {
        let mut in_flight: std::collections::VecDeque<(View, u64)> = Default::default();
        let mut chosen = Vec::new();
        for f in 0..frames {
            let mut v = view(Rung {
                method: Method::Hybrid,
                bound: BoundKind::Chunks,
                level: 1,
            });
            v.auto = false;
            auto.apply(&mut v);
            let i = auto
                .rungs()
                .iter()
                .position(|r| r.level == v.level)
                .unwrap_or(0);
            let now = auto
                .rungs()
                .iter()
                .position(|r| *r == auto.current())
                .unwrap_or(0);
            chosen.push((i, now));
            in_flight.push_back((v, f));
            if in_flight.len() > 2
                && let Some((v, f)) = in_flight.pop_front()
            {
                let i = auto
                    .rungs()
                    .iter()
                    .position(|r| r.level == v.level)
                    .unwrap_or(0);
                let (d, c) = model.times(i, f);
                auto.record(&v, d, c, true);
            }
        }
        chosen
    }

    /// From either end of a 16-rung ladder it reaches the best rung (within one: the cost
    /// there is within 10% of the best), and once there it probes rarely and does not
    /// oscillate.
    #[test]
    fn climbs_to_the_lowest_cost_and_stays() {
        for (start, best) in [(0usize, 10.0f64), (15, 4.0), (7, 7.3)] {
            let mut auto = AutoLevel::new(ladder(16), start);
            let mut model = Model { best, noise: 99 };
            let chosen = fly(&mut auto, &mut model, 300);
            let settled = auto.current();
            let at = auto.rungs().iter().position(|r| *r == settled).unwrap_or(0);
            // The drift moves the best rung by 0.6 over the flight.
            let best_end = best + 0.6;
            assert!(
                (at as f64 - best_end).abs() <= 1.5,
                "from {start}: settled at {at}, best {best_end}; moves {:?}",
                auto.moves
            );
            // Over the last 100 frames: few probe frames (off the rung it was on), few moves.
            let tail = &chosen[200..];
            let off = tail.iter().filter(|(i, now)| i != now).count();
            assert!(off <= 16, "from {start}: {off} of 100 frames were probes");
            let late_moves = auto.moves.iter().filter(|m| m.0 > 200).count();
            assert!(
                late_moves <= 2,
                "from {start}: {late_moves} moves late: {:?}",
                auto.moves
            );
        }
    }

    /// Two rungs of equal cost: no move between them, whatever the noise.
    #[test]
    fn a_tie_never_flips() {
        let mut auto = AutoLevel::new(ladder(2), 0);
        let mut model = Model {
            best: 0.5,
            noise: 7,
        };
        // No drift: a tie all along.
        let mut in_flight = Vec::new();
        for _ in 0..400 {
            let r = auto.next_rung();
            in_flight.push(r);
            if in_flight.len() > 2 {
                let r = in_flight.remove(0);
                let i = usize::from(r.level == 1);
                let (d, c) = model.times(i, 0);
                let v = view(r);
                auto.record(&v, d, c, true);
            }
        }
        assert!(auto.moves.is_empty(), "moves {:?}", auto.moves);
    }
}
