//! Random delays (seeded, a few milliseconds at most) in every stage: no workspace ever pairs
//! a camera with another frame's distance buffer or colour, no frame is dropped or reordered,
//! nothing deadlocks; and a failing or panicking stage ends the run cleanly with its error.
#![allow(clippy::unwrap_used)]

use std::sync::mpsc;
use std::time::Duration;

use hc_cast::{Camera, DistanceBuffer, Effects, Method, SurfaceKind};
use hc_pipeline::{
    CastStage, DistanceStage, FrameSource, FrameStats, Observer, PipelineConfig, PipelineError,
    Sink, Stage, StageError, Stages, View, Workspace, run_pipelined, run_sequential,
};

/// xorshift64*: the delays' randomness, seeded per stage.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// Sleeps 0..max_us microseconds, more often short than long.
    fn delay(&mut self, max_us: u64) {
        let r = self.next();
        let us = if r.is_multiple_of(4) {
            r % max_us.max(1)
        } else {
            r % (max_us / 8).max(1)
        };
        std::thread::sleep(Duration::from_micros(us));
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Fail {
    None,
    Error(Option<Stage>, u64),
    Panic(Option<Stage>, u64),
    ObserverError(u64),
}

fn check(fail: Fail, stage: Option<Stage>, frame: u64) -> Result<(), StageError> {
    match fail {
        Fail::Error(s, f) if s == stage && f == frame => Err(format!("injected at {frame}").into()),
        Fail::Panic(s, f) if s == stage && f == frame => panic!("injected panic at {frame}"),
        _ => Ok(()),
    }
}

/// Frame k's view: the eye's x is k, so any stage can tell which frame a view belongs to.
fn view_of(k: u64, w: u32, h: u32) -> View {
    View {
        camera: Camera {
            eye: glam::DVec3::new(k as f64, 1.0, 0.0),
            yaw: 0.0,
            pitch: 0.0,
            fov_y: 1.0,
            width: w,
            height: h,
        },
        method: if k.is_multiple_of(3) {
            Method::Hybrid
        } else {
            Method::Raster
        },
        bound: hc_cast::BoundKind::Pyramid,
        level: 1 + (k % 4) as usize,
        effects: Effects::BASIC,
        surface: SurfaceKind::Bilinear,
        profile: 0,
        supersample: 1,
        auto: false,
        source: None,
    }
}

struct Source {
    rng: Rng,
    frames: u64,
    fail: Fail,
    /// Viewports change every 17 frames, so buffers are resized in flight too.
    sizes: [(u32, u32); 2],
}
impl FrameSource for Source {
    fn next_view(&mut self, frame: u64) -> Result<Option<View>, StageError> {
        self.rng.delay(300);
        check(self.fail, None, frame)?;
        let (w, h) = self.sizes[(frame / 17 % 2) as usize];
        Ok((frame < self.frames).then(|| view_of(frame, w, h)))
    }
}

/// Writes a fingerprint of the camera (eye x, and the level) into every pixel.
struct Dist {
    rng: Rng,
    fail: Fail,
}
impl DistanceStage for Dist {
    fn name(&self) -> &'static str {
        "mock"
    }
    fn fill(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        assert_eq!(
            (out.width, out.height),
            (view.camera.width, view.camera.height)
        );
        let frame = view.camera.eye.x as u64;
        check(self.fail, Some(Stage::Distance), frame)?;
        let tag = (view.camera.eye.x * 10.0) as f32 + view.level as f32;
        for (i, t) in out.t.iter_mut().enumerate() {
            *t = tag;
            if i == 0 {
                self.rng.delay(2000);
            }
        }
        Ok(())
    }
}

/// Checks the distance buffer belongs to the workspace's camera, then writes the frame number
/// into every pixel.
struct Cast {
    rng: Rng,
    fail: Fail,
    mismatches: u64,
}
impl CastStage for Cast {
    fn cast(&mut self, ws: &mut Workspace) -> Result<(), StageError> {
        check(self.fail, Some(Stage::Cast), ws.frame)?;
        assert_eq!(
            view_of(ws.frame, ws.view.camera.width, ws.view.camera.height),
            ws.view
        );
        let tag = (ws.view.camera.eye.x * 10.0) as f32 + ws.view.level as f32;
        if ws.distance.t.iter().any(|&t| t != tag) {
            self.mismatches += 1;
        }
        self.rng.delay(3000);
        let c = &ws.view.camera;
        ws.color.layout(c.width, c.height, 8, false);
        for tb in &mut ws.color.tiles {
            tb.t_hit.fill(ws.frame as f32);
        }
        Ok(())
    }
}

struct Show {
    rng: Rng,
    fail: Fail,
    shown: Vec<u64>,
    mismatches: u64,
}
impl Sink for Show {
    fn show(&mut self, ws: &Workspace) -> Result<(), StageError> {
        check(self.fail, Some(Stage::Display), ws.frame)?;
        let ok_view = view_of(ws.frame, ws.view.camera.width, ws.view.camera.height) == ws.view;
        let tag = (ws.view.camera.eye.x * 10.0) as f32 + ws.view.level as f32;
        let ok_dist = ws.distance.t.iter().all(|&t| t == tag);
        let ok_color = ws
            .color
            .tiles
            .iter()
            .all(|tb| tb.t_hit.iter().all(|&t| t == ws.frame as f32));
        let ok_size =
            (ws.color.width, ws.color.height) == (ws.view.camera.width, ws.view.camera.height);
        if !(ok_view && ok_dist && ok_color && ok_size) {
            self.mismatches += 1;
        }
        self.shown.push(ws.frame);
        self.rng.delay(1500);
        Ok(())
    }
}

struct Obs {
    fail: Fail,
}
impl Observer for Obs {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        match self.fail {
            Fail::ObserverError(f) if f == st.frame => Err("observer full".into()),
            _ => Ok(()),
        }
    }
}

struct Outcome {
    result: Result<u64, String>,
    shown: Vec<u64>,
    mismatches: u64,
}

/// Runs one configuration on its own thread with a watchdog: a run that takes more than 60 s
/// is a deadlock.
fn run(seed: u64, frames: u64, ring: Option<usize>, fail: Fail) -> Outcome {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let mut source = Source {
            rng: Rng(seed | 1),
            frames,
            fail,
            sizes: [(24, 16), (17, 9)],
        };
        let mut dist = Dist {
            rng: Rng(seed * 3 + 1),
            fail,
        };
        let mut cast = Cast {
            rng: Rng(seed * 5 + 1),
            fail,
            mismatches: 0,
        };
        let mut show = Show {
            rng: Rng(seed * 7 + 1),
            fail,
            shown: Vec::new(),
            mismatches: 0,
        };
        let mut obs = Obs { fail };
        let mut observers: [&mut dyn Observer; 1] = [&mut obs];
        let stages = Stages {
            source: &mut source,
            distance: &mut dist,
            cast: &mut cast,
            sink: &mut show,
            observers: &mut observers,
        };
        let r = match ring {
            Some(n) => run_pipelined(&PipelineConfig { workspaces: n }, stages),
            None => run_sequential(stages),
        };
        std::panic::set_hook(prev);
        let _ = tx.send(Outcome {
            result: r
                .map(|s| s.frames)
                .map_err(|e: PipelineError| e.to_string()),
            shown: show.shown,
            mismatches: show.mismatches + cast.mismatches,
        });
    });
    rx.recv_timeout(Duration::from_secs(60))
        .unwrap_or_else(|_| {
            panic!("seed {seed} ring {ring:?} {fail:?}: no result in 60 s (deadlock)")
        })
}

#[test]
fn random_delays_never_mismatch_drop_or_reorder() {
    let seed0 = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64);
    println!("seed base {seed0}");
    let mut total = 0;
    for (i, ring) in [Some(3), Some(4), Some(5), Some(3), None]
        .into_iter()
        .enumerate()
    {
        let seed = seed0.wrapping_add(i as u64 * 7919);
        let o = run(seed, 120, ring, Fail::None);
        assert_eq!(o.result, Ok(120), "seed {seed} ring {ring:?}");
        assert_eq!(
            o.shown,
            (0..120).collect::<Vec<_>>(),
            "seed {seed}: dropped or reordered"
        );
        assert_eq!(
            o.mismatches, 0,
            "seed {seed} ring {ring:?}: mismatched workspace"
        );
        total += o.shown.len();
    }
    println!("{total} frames checked");
}

#[test]
fn a_failing_stage_stops_the_run_with_its_error() {
    let cases = [
        (
            Fail::Error(None, 9),
            "frame source stage, frame 9: injected",
        ),
        (
            Fail::Error(Some(Stage::Distance), 5),
            "distance stage, frame 5: injected",
        ),
        (
            Fail::Error(Some(Stage::Cast), 7),
            "cast stage, frame 7: injected",
        ),
        (
            Fail::Error(Some(Stage::Display), 3),
            "display stage, frame 3: injected",
        ),
        (
            Fail::Panic(Some(Stage::Distance), 4),
            "distance stage panicked at frame 4",
        ),
        (
            Fail::Panic(Some(Stage::Cast), 6),
            "cast stage panicked at frame 6",
        ),
        (
            Fail::Panic(Some(Stage::Display), 2),
            "display stage panicked at frame 2",
        ),
        (
            Fail::Panic(None, 8),
            "frame source stage panicked at frame 8",
        ),
        (Fail::ObserverError(4), "statistics, frame 4"),
    ];
    for (k, (fail, want)) in cases.into_iter().enumerate() {
        for ring in [Some(3), Some(4), None] {
            let o = run(100 + k as u64, 40, ring, fail);
            let e = o.result.expect_err("the run should fail");
            assert!(e.contains(want), "{fail:?} ring {ring:?}: got '{e}'");
            // What was shown before the failure is a prefix of the sequence, in order.
            assert_eq!(o.shown, (0..o.shown.len() as u64).collect::<Vec<_>>());
            assert_eq!(o.mismatches, 0);
        }
    }
}

#[test]
fn fewer_than_three_workspaces_are_refused() {
    let mut source = Source {
        rng: Rng(1),
        frames: 1,
        fail: Fail::None,
        sizes: [(4, 4); 2],
    };
    let mut dist = Dist {
        rng: Rng(1),
        fail: Fail::None,
    };
    let mut cast = Cast {
        rng: Rng(1),
        fail: Fail::None,
        mismatches: 0,
    };
    let mut show = Show {
        rng: Rng(1),
        fail: Fail::None,
        shown: Vec::new(),
        mismatches: 0,
    };
    let r = run_pipelined(
        &PipelineConfig { workspaces: 2 },
        Stages {
            source: &mut source,
            distance: &mut dist,
            cast: &mut cast,
            sink: &mut show,
            observers: &mut [],
        },
    );
    assert!(matches!(r, Err(PipelineError::TooFewWorkspaces(2))));
}
