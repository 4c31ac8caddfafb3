//! The steady state of the pipeline allocates nothing: real stages (the `cpu` distance source,
//! the tile caster on two workers, the null sink and the JSON-lines statistics writer) over a
//! camera path, counted by a global allocator. This binary holds only this test, so nothing
//! else allocates meanwhile.
#![allow(clippy::unwrap_used)]

mod common;

use hc_cast::{Method, RenderParams};
use hc_jobs::CountingAllocator;
use hc_pipeline::{
    CpuDistanceStage, FrameStats, JsonLines, NullSink, Observer, PipelineConfig, StageError,
    Stages, TileCaster, run_pipelined, run_sequential,
};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator::new();

/// Reads the allocation counter when frame `from` and the last frame are displayed.
struct Window {
    from: u64,
    last: u64,
    at_from: u64,
    at_last: u64,
}
impl Observer for Window {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        if st.frame == self.from {
            self.at_from = GLOBAL.allocations();
        }
        if st.frame == self.last {
            self.at_last = GLOBAL.allocations();
        }
        Ok(())
    }
}

#[test]
fn steady_state_allocates_nothing() {
    let t = common::terrain(hc_gen::Kind::Fbm, 129, 3);
    let frames = 40u32;
    for pipelined in [true, false] {
        for method in [Method::Raster, Method::Hybrid, Method::Coherence] {
            // The path changes level and effects before frame 10, so the window sees only a
            // steady state (the camera still moves every frame).
            let mut source = common::path_source(&t, method, 120, 80, frames);
            let (h_min, _) = t.field.height_range();
            let mut distance = CpuDistanceStage::new(&t.pyramid, t.field.cell() as f32, h_min, 1.0);
            let mut caster =
                TileCaster::new(&t.field, &t.mipmap, RenderParams::exact(), 2).unwrap();
            let mut sink = NullSink;
            let mut window = Window {
                from: 30,
                last: u64::from(frames) - 1,
                at_from: 0,
                at_last: 0,
            };
            let mut jsonl =
                JsonLines::new(std::io::BufWriter::with_capacity(1 << 20, std::io::sink()));
            let mut observers: [&mut dyn Observer; 2] = [&mut jsonl, &mut window];
            let stages = Stages {
                source: &mut source,
                distance: &mut distance,
                cast: &mut caster,
                sink: &mut sink,
                observers: &mut observers,
            };
            let s = if pipelined {
                run_pipelined(&PipelineConfig::default(), stages)
            } else {
                run_sequential(stages)
            }
            .unwrap();
            assert_eq!(s.frames, u64::from(frames));
            let n = window.at_last - window.at_from;
            println!(
                "{} pipelined {pipelined}: {n} allocations in frames 30..39",
                method.name()
            );
            assert_eq!(
                n,
                0,
                "{} pipelined {pipelined}: {n} allocations in the steady state",
                method.name()
            );
        }
    }
}
