//! The stages' interfaces. The pipeline calls them; implementations live beside
//! ([`crate::TileCaster`], [`crate::CpuDistanceStage`], the sinks) or in other crates (the GPU
//! module, the viewer's window).

use hc_cast::DistanceBuffer;

use crate::stats::FrameStats;
use crate::view::View;
use crate::workspace::{DistanceDetail, Workspace};

/// A stage's failure, as the stage reports it.
pub type StageError = Box<dyn std::error::Error + Send + Sync>;

/// Where frames come from: a camera path, a fixed camera, the viewer's input. Called on the
/// GPU/display thread just before the distance stage, so scene changes enter the pipeline
/// with the frame they belong to.
pub trait FrameSource {
    /// The view of frame `frame` (0, 1, ...), or `None` when the sequence is over.
    fn next_view(&mut self, frame: u64) -> Result<Option<View>, StageError>;
}

/// The distance stage (paper section 6.3): fills a frame's distance buffer for its view. Runs
/// on the GPU/display thread (GPU and display share the device, paper section 6.2).
pub trait DistanceStage {
    /// Short name for statistics (`cpu`, `vulkan`, `exact`).
    fn name(&self) -> &'static str;
    /// Fills `out` (sized to the viewport) for `view`: `t_start <= t_hit` per pixel, BYPASS or
    /// INSIDE.
    fn fill(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError>;

    /// Starts the work for `view` where a device can do it while this thread does other
    /// things (the pipeline shows a finished frame meanwhile); [`DistanceStage::collect`]
    /// finishes it. By default there is nothing to start and `collect` does all of `fill`.
    fn submit(&mut self, view: &View) -> Result<(), StageError> {
        let _ = view;
        Ok(())
    }

    /// Finishes what [`DistanceStage::submit`] started for `view`, into `out`.
    fn collect(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        self.fill(view, out)
    }

    /// What the last `collect` (or `fill`) spent waiting and reading back, and what it drew.
    fn detail(&self) -> DistanceDetail {
        DistanceDetail::default()
    }

    /// The device the last frame's work ran on, and whether it is a CPU implementation
    /// (lavapipe: it shares the cores with the casters); `None` for work on this thread.
    fn device(&self) -> Option<(&str, bool)> {
        None
    }
}

/// The cast stage (paper section 6.4): casts and shades a workspace's colour buffer from its
/// view and distance buffer. Runs on its own thread, feeding the job system.
pub trait CastStage: Send {
    /// Casts `ws` (its colour buffer, tile records and statistics).
    fn cast(&mut self, ws: &mut Workspace) -> Result<(), StageError>;
}

/// The display stage's output (paper section 6.5): a window, a PNG sequence, nothing.
pub trait Sink {
    /// Shows (or writes) a finished frame. The workspace goes back to the distance stage when
    /// this returns, so a sink that keeps pixels copies them.
    fn show(&mut self, ws: &Workspace) -> Result<(), StageError>;
}

/// Receives every frame's statistics on the display thread, after the sink.
pub trait Observer {
    /// One frame's statistics.
    fn frame(&mut self, stats: &FrameStats<'_>) -> Result<(), StageError>;
}
