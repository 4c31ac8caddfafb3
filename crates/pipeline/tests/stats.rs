//! The statistics stream: one report per frame over the channel, one JSON line per frame, and
//! the bounding stage named right when one stage is made slow.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use hc_cast::{Camera, DistanceBuffer, Effects, Method, SurfaceKind};
use hc_pipeline::{
    CastStage, ChannelObserver, DistanceStage, FixedSource, JsonLines, NullSink, Observer,
    PipelineConfig, Stage, StageError, Stages, View, Workspace, run_pipelined, run_sequential,
};

struct SlowDistance(Duration);
impl DistanceStage for SlowDistance {
    fn name(&self) -> &'static str {
        "slow"
    }
    fn fill(&mut self, _view: &View, _out: &mut DistanceBuffer) -> Result<(), StageError> {
        std::thread::sleep(self.0);
        Ok(())
    }
}

struct SlowCast(Duration);
impl CastStage for SlowCast {
    fn cast(&mut self, ws: &mut Workspace) -> Result<(), StageError> {
        let c = ws.view.camera;
        ws.color.layout(c.width, c.height, 8, false);
        std::thread::sleep(self.0);
        Ok(())
    }
}

fn view() -> View {
    View {
        camera: Camera {
            eye: glam::DVec3::new(0.0, 10.0, 0.0),
            yaw: 0.0,
            pitch: -0.3,
            fov_y: 1.0,
            width: 20,
            height: 12,
        },
        method: Method::Raster,
        bound: hc_cast::BoundKind::Pyramid,
        level: 1,
        effects: Effects::BASIC,
        surface: SurfaceKind::Bilinear,
        profile: 0,
        supersample: 1,
        auto: false,
        source: None,
    }
}

fn run(
    dist_ms: u64,
    cast_ms: u64,
    pipelined: bool,
) -> (Vec<hc_pipeline::FrameRecord>, Vec<serde_json::Value>) {
    let mut source = FixedSource {
        view: view(),
        frames: 12,
    };
    let mut distance = SlowDistance(Duration::from_millis(dist_ms));
    let mut cast = SlowCast(Duration::from_millis(cast_ms));
    let mut sink = NullSink;
    let (mut chan, rx) = ChannelObserver::new();
    let mut lines = JsonLines::new(Vec::new());
    {
        let mut observers: [&mut dyn Observer; 2] = [&mut chan, &mut lines];
        let stages = Stages {
            source: &mut source,
            distance: &mut distance,
            cast: &mut cast,
            sink: &mut sink,
            observers: &mut observers,
        };
        let s = if pipelined {
            run_pipelined(&PipelineConfig::default(), stages)
        } else {
            run_sequential(stages)
        }
        .unwrap();
        assert_eq!(s.frames, 12);
    }
    let reports: Vec<_> = rx.try_iter().collect();
    let text = String::from_utf8(lines.finish().unwrap()).unwrap();
    // The owned records and the written lines are one schema: every line parses back into
    // exactly the record the channel carried.
    let parsed: Vec<hc_pipeline::FrameRecord> = text
        .lines()
        .map(|l| hc_pipeline::FrameRecord::parse(l).unwrap())
        .collect();
    assert_eq!(parsed, reports);
    let json = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (reports, json)
}

#[test]
fn the_stream_names_the_stage_that_bounds_the_frame_rate() {
    for pipelined in [true, false] {
        let (reports, json) = run(25, 2, pipelined);
        assert_eq!(reports.len(), 12);
        assert_eq!(json.len(), 12);
        // Past the first frames (pipeline fill), the slow distance stage bounds every frame.
        for r in &reports[2..] {
            assert_eq!(r.bound, Stage::Distance, "pipelined {pipelined}: {r:?}");
        }
        // The spans order the stages of each frame: submit, collect (ending the distance
        // stage), cast, display.
        for r in &reports {
            let sp = r.spans;
            assert!(
                sp.submit[0] <= sp.submit[1] && sp.submit[1] <= sp.collect[0],
                "{sp:?}"
            );
            assert!((sp.collect[1] - sp.distance[1]).abs() < 1e-9, "{sp:?}");
            assert!(
                sp.distance[1] <= sp.cast[0] && sp.cast[1] <= sp.display[0],
                "{sp:?}"
            );
            assert!(r.spans.collect[1] - r.spans.collect[0] >= 24.0, "{sp:?}");
        }
        for (k, j) in json.iter().enumerate() {
            assert_eq!(j["frame"], k);
            assert_eq!(j["distance_source"], "slow");
            assert!(j["distance_ms"].as_f64().unwrap() >= 24.0);
        }
        let (reports, _) = run(2, 25, pipelined);
        for r in &reports[2..] {
            assert_eq!(r.bound, Stage::Cast, "pipelined {pipelined}: {r:?}");
        }
        // Pipelined, frame k+1's distance stage runs while frame k is cast (paper Table 1);
        // one after the other, it starts only once frame k has been shown. Read from the
        // recorded spans, not from timings a sequential run could also meet.
        for w in reports[1..].windows(2) {
            let (k, next) = (&w[0].spans, &w[1].spans);
            if pipelined {
                assert!(
                    next.distance[0] < k.cast[1],
                    "frame {}'s distance {:?} does not overlap frame {}'s cast {:?}",
                    w[1].frame,
                    next.distance,
                    w[0].frame,
                    k.cast
                );
            } else {
                assert!(next.distance[0] >= k.display[1], "{k:?} then {next:?}");
            }
        }
    }
}
