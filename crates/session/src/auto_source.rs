//! `--distance auto` over sources (issue 30, item 2): which distance source serves a frame,
//! chosen, like the level, from the stage times measured on the frames before it.
//!
//! Each source the session can run has its own `--level auto` ladder ([`AutoLevel`]; the
//! `tiles` source's is over pyramid levels, the GPU module's over the session's kind of
//! volume), and each ladder's first rung is no distance stage at all (`quadtree` from the
//! eye). Frames go to one source — the *current* one — whose ladder climbs as it would alone.
//! Every so often the other source is *probed*: [`PROBE_FRAMES`] frames at its own ladder's
//! current rung (one more the first time: its first frame builds its pipeline or uploads its
//! mesh). The session moves to it only when the probe's median cost (the slower stage when
//! pipelined, the sum otherwise, as the ladders count it) beats the current source's moving
//! average by [`HYSTERESIS`]; a losing probe doubles the wait before the next, up to
//! [`MAX_PERIOD`] frames, which bounds what the probes cost once settled (a CPU Vulkan device
//! probed against the `tiles` source: 3 frames in 64 at worst).
//!
//! The source to start on is the one expected to win: the GPU module on a real device, the
//! `tiles` source where the only Vulkan device is a CPU implementation (lavapipe: the distance
//! stage would run on the casters' own cores) or where there is none.

use hc_cast::{BoundKind, Method};
use hc_pipeline::{Source, View};

use crate::auto::{AutoLevel, BASE_PERIOD, Estimate, HYSTERESIS, MAX_PERIOD, Probe, frame_cost};

/// One source the controller may send frames to, with its own level ladder.
#[derive(Clone, Debug)]
struct Arm {
    /// The source frames ask for (`None`: the session's own choice, for a single arm).
    source: Option<Source>,
    ladder: AutoLevel,
    /// The frames' cost at this source.
    est: Estimate,
    /// Frames issued.
    frames: u64,
}

/// The controller: which source and which rung of its ladder a frame gets.
#[derive(Clone, Debug)]
pub struct AutoChoice {
    arms: Vec<Arm>,
    at: usize,
    probe: Option<Probe>,
    next_probe: u64,
    period: u64,
    issued: u64,
    /// Which of the other sources the next probe takes (1: the next after the current).
    turn: usize,
    /// Switches of source made, as (frame issued next, the source's name).
    pub switches: Vec<(u64, &'static str)>,
    /// The method and kind of volume of the view the controller was made for.
    base: (Method, BoundKind),
}

impl AutoChoice {
    /// A controller over `ladders`, one per source, the first where frames start, for views
    /// of `base`'s method and kind of volume.
    pub fn new(base: (Method, BoundKind), ladders: Vec<(Option<Source>, AutoLevel)>) -> Self {
        assert!(!ladders.is_empty(), "a controller needs a ladder");
        AutoChoice {
            arms: ladders
                .into_iter()
                .map(|(source, ladder)| Arm {
                    source,
                    ladder,
                    est: Estimate::default(),
                    frames: 0,
                })
                .collect(),
            at: 0,
            probe: None,
            next_probe: BASE_PERIOD,
            period: BASE_PERIOD,
            issued: 0,
            turn: 0,
            switches: Vec::new(),
            base,
        }
    }

    /// The method and kind of volume of the view it was made for.
    pub fn base(&self) -> (Method, BoundKind) {
        self.base
    }

    /// The ladder of the source frames go to now.
    pub fn ladder(&self) -> &AutoLevel {
        &self.arms[self.at].ladder
    }

    /// The source frames go to now (`None`: the session's own choice).
    pub fn source(&self) -> Option<Source> {
        self.arms[self.at].source
    }

    /// The sources this controller chooses between, the one it started on first.
    pub fn sources(&self) -> Vec<Option<Source>> {
        self.arms.iter().map(|a| a.source).collect()
    }

    /// Frames issued to each source, in [`AutoChoice::sources`]' order.
    pub fn frames(&self) -> Vec<u64> {
        self.arms.iter().map(|a| a.frames).collect()
    }

    /// Frames issued to each rung that got any, by [`crate::Rung::describe`] (prefixed with
    /// the source's name where there are several sources).
    pub fn rung_frames(&self) -> std::collections::BTreeMap<String, u64> {
        let mut m = std::collections::BTreeMap::new();
        for a in &self.arms {
            for (r, n) in a.ladder.rungs().iter().zip(a.ladder.frames()) {
                if *n == 0 {
                    continue;
                }
                let key = match self.arms.len() {
                    1 => r.describe(),
                    _ if !r.method.needs_distance() => r.describe(),
                    _ => format!("{}: {}", name(a.source), r.describe()),
                };
                *m.entry(key).or_insert(0) += n;
            }
        }
        m
    }

    /// Moves made: level moves within every source's ladder, and switches of source.
    pub fn moves(&self) -> usize {
        self.switches.len()
            + self
                .arms
                .iter()
                .map(|a| a.ladder.moves.len())
                .sum::<usize>()
    }

    /// One line for a summary: the current ladder's, and the sources' shares when there are
    /// several.
    pub fn summary(&self) -> String {
        let here = self.ladder().summary();
        if self.arms.len() < 2 {
            return here;
        }
        let shares: Vec<String> = self
            .arms
            .iter()
            .map(|a| format!("{} x{}", name(a.source), a.frames))
            .collect();
        format!(
            "{here}; source {} now, {} switches; sources: {}",
            name(self.source()),
            self.switches.len(),
            shares.join(", ")
        )
    }

    /// Sets `view`'s source and volume for the next frame issued (a view whose method has no
    /// distance stage to tune is left as it is, as [`AutoLevel::apply`] leaves it).
    pub fn apply(&mut self, view: &mut View) {
        if !view.method.needs_distance() || view.method == Method::Oracle {
            return;
        }
        self.issued += 1;
        if self.probe.is_none() && self.arms.len() > 1 && self.issued >= self.next_probe {
            // The others in turn.
            self.turn = self.turn % (self.arms.len() - 1) + 1;
            let arm = (self.at + self.turn) % self.arms.len();
            self.probe = Some(Probe::new(arm, self.arms[arm].est.seen == 0));
        }
        let i = Probe::issue(&mut self.probe, self.at);
        let arm = &mut self.arms[i];
        if i == self.at {
            arm.ladder.apply(view);
        } else {
            arm.ladder.apply_current(view);
        }
        view.source = arm.source;
        arm.frames += 1;
    }

    /// A finished frame, issued with `view` and served by the source named `served`: its
    /// distance and cast stage times (ms), and whether the stages ran pipelined. A frame a
    /// switch sent elsewhere than it asked (the viewer's `C` key) is not counted.
    pub fn record(
        &mut self,
        view: &View,
        served: &str,
        distance_ms: f64,
        cast_ms: f64,
        pipelined: bool,
    ) {
        let Some(i) = self.arms.iter().position(|a| a.source == view.source) else {
            return;
        };
        let needs = view.method.needs_distance();
        if needs && view.source.is_some_and(|s| s.name() != served) {
            return;
        }
        let arm = &mut self.arms[i];
        arm.ladder.record(view, distance_ms, cast_ms, pipelined);
        let cost = frame_cost(distance_ms, cast_ms, pipelined);
        // The source's first frame builds its pipeline or uploads its mesh.
        if !arm.est.measure(cost, (distance_ms, cast_ms), needs) {
            return;
        }
        let Some(probe) = self.probe.as_mut().and_then(|p| p.take(i, cost)) else {
            return;
        };
        self.probe = None;
        let Some(here) = self.arms[self.at].est.cost else {
            self.next_probe = self.issued + BASE_PERIOD;
            return;
        };
        if probe < here * (1.0 - HYSTERESIS) {
            self.at = i;
            self.arms[i].est.cost = Some(probe);
            self.switches.push((self.issued, name(self.arms[i].source)));
            self.period = BASE_PERIOD;
        } else {
            self.period = (self.period * 2).min(MAX_PERIOD);
        }
        self.next_probe = self.issued + self.period;
    }
}

/// A source's name in a summary.
fn name(source: Option<Source>) -> &'static str {
    source.map_or("the session's", Source::name)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ladder of `n` pyramid levels (the coarsest first) under the `quadtree` rung.
    fn ladder(n: usize) -> AutoLevel {
        let volumes: Vec<(BoundKind, usize)> =
            (1..=n).rev().map(|l| (BoundKind::Pyramid, l)).collect();
        AutoLevel::ladder(Method::Hybrid, &volumes, (BoundKind::Pyramid, n / 2))
    }

    fn view() -> View {
        View {
            camera: hc_cast::Camera::look_at(
                glam::DVec3::new(0.0, 10.0, 0.0),
                glam::DVec3::new(10.0, 0.0, 10.0),
                45.0,
                8,
                8,
            )
            .unwrap_or_else(|| panic!("camera")),
            method: Method::Hybrid,
            bound: BoundKind::Pyramid,
            level: 1,
            effects: hc_cast::Effects::BASIC,
            surface: hc_cast::SurfaceKind::Bilinear,
            profile: 0,
            supersample: 1,
            auto: true,
            source: None,
        }
    }

    /// Frame cost by source: `vulkan` costs `gpu` ms a frame, `tiles` `tiles` ms, at every
    /// level (the quadtree rung 3x the cheaper), with 8% noise; frames are measured two after
    /// they are issued, as through the pipeline. Returns the frames each source got.
    fn fly(auto: &mut AutoChoice, gpu: f64, tiles: f64, frames: u64) -> (u64, u64) {
        let mut noise = 0x9E37_79B9_7F4A_7C15u64;
        let mut in_flight = std::collections::VecDeque::new();
        let mut got = (0, 0);
        for _ in 0..frames {
            let mut v = view();
            auto.apply(&mut v);
            match v.source {
                Some(Source::Vulkan) => got.0 += 1,
                _ => got.1 += 1,
            }
            in_flight.push_back(v);
            if in_flight.len() > 2
                && let Some(v) = in_flight.pop_front()
            {
                noise ^= noise << 13;
                noise ^= noise >> 7;
                noise ^= noise << 17;
                let jitter = 1.0 + 0.08 * ((noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                let base = match v.source {
                    _ if !v.method.needs_distance() => 3.0 * gpu.min(tiles),
                    Some(Source::Vulkan) => gpu,
                    _ => tiles,
                };
                let served = v.source.map_or("cpu", Source::name);
                auto.record(&v, served, 0.5 * base * jitter, base * jitter, true);
            }
        }
        got
    }

    /// Started on the slower source, it switches to the faster within a few probes and stays:
    /// the slower one gets few frames once settled.
    #[test]
    fn moves_to_the_faster_source_and_stays() {
        for (first, gpu, tiles) in [(Source::Vulkan, 80.0, 40.0), (Source::Tiles, 20.0, 50.0)] {
            let other = if first == Source::Vulkan {
                Source::Tiles
            } else {
                Source::Vulkan
            };
            let mut auto = AutoChoice::new(
                (Method::Hybrid, BoundKind::Pyramid),
                vec![(Some(first), ladder(4)), (Some(other), ladder(4))],
            );
            let (g, t) = fly(&mut auto, gpu, tiles, 400);
            let faster = if gpu < tiles {
                Source::Vulkan
            } else {
                Source::Tiles
            };
            assert_eq!(auto.source(), Some(faster), "{}", auto.summary());
            assert_eq!(auto.switches.len(), 1, "{:?}", auto.switches);
            let slower_frames = if faster == Source::Vulkan { t } else { g };
            assert!(
                slower_frames <= 40,
                "{slower_frames} of 400 frames on the slower source"
            );
        }
    }

    /// Two sources of equal cost: it never switches, whatever the noise.
    #[test]
    fn equal_sources_never_flip() {
        let mut auto = AutoChoice::new(
            (Method::Hybrid, BoundKind::Pyramid),
            vec![
                (Some(Source::Tiles), ladder(3)),
                (Some(Source::Vulkan), ladder(3)),
            ],
        );
        fly(&mut auto, 30.0, 30.0, 400);
        assert!(auto.switches.is_empty(), "{:?}", auto.switches);
        assert_eq!(auto.source(), Some(Source::Tiles));
    }

    /// A frame served by another source than it asked for is not counted for either.
    #[test]
    fn a_frame_served_elsewhere_is_not_counted() {
        let mut auto = AutoChoice::new(
            (Method::Hybrid, BoundKind::Pyramid),
            vec![(Some(Source::Tiles), ladder(3))],
        );
        let mut v = view();
        auto.apply(&mut v);
        assert_eq!(v.source, Some(Source::Tiles));
        for _ in 0..4 {
            auto.record(&v, "cpu", 1.0, 1.0, true);
        }
        assert_eq!(auto.arms[0].est.seen, 0);
        auto.record(&v, "tiles", 1.0, 1.0, true);
        assert_eq!(auto.arms[0].est.seen, 1);
    }
}
