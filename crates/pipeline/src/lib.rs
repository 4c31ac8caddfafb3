//! Workspaces, stages and the pipeline of paper section 6: the distance stage (GPU module,
//! or the `cpu` source) fills frame N+1's distance buffer while the job system casts frame N
//! and the display stage shows frame N-1; workspaces circulate in a ring by moving boxes.
//!
//! ```
//! use hc_cast::{Camera, Effects, Method, RenderParams, SurfaceKind};
//! use hc_field::{CellMipmap, Grid, HeightField, MaxPyramid, Quant};
//! use hc_pipeline::{
//!     Capture, CpuDistanceStage, FixedSource, PipelineConfig, Stages, TileCaster, View,
//!     run_pipelined,
//! };
//!
//! // A tiny 3 x 3 field with a bump, its one-level pyramid and empty mipmap.
//! let q = [0u16, 0, 0, 0, 50, 0, 0, 0, 0];
//! let field = HeightField::new(Grid::from_row_major_u16(3, 3, &q, Quant::IDENTITY, 0), 10.0);
//! let top = Grid::from_row_major_u16(2, 2, &[50; 4], Quant::IDENTITY, 0);
//! let pyramid = MaxPyramid::new(vec![top]);
//! let mipmap = CellMipmap::default();
//! let camera = Camera::look_at(
//!     glam::DVec3::new(10.0, 80.0, -30.0), glam::DVec3::new(10.0, 0.0, 10.0), 40.0, 32, 24,
//! ).unwrap();
//! let view = View {
//!     camera, method: Method::Raster, bound: hc_cast::BoundKind::Pyramid, level: 1,
//!     effects: Effects::BASIC,
//!     surface: SurfaceKind::Bilinear, profile: 0, supersample: 1, auto: false, source: None,
//! };
//! let mut caster = TileCaster::new(&field, &mipmap, RenderParams::exact(), 2).unwrap();
//! let mut distance = CpuDistanceStage::new(&pyramid, 10.0, 0.0, 1.0);
//! let mut source = FixedSource { view, frames: 4 };
//! let mut sink = Capture::default();
//! let summary = run_pipelined(&PipelineConfig::default(), Stages {
//!     source: &mut source, distance: &mut distance, cast: &mut caster, sink: &mut sink,
//!     observers: &mut [],
//! }).unwrap();
//! assert_eq!((summary.frames, sink.frame), (4, Some(3)));
//! assert!(sink.t_hit.iter().any(|&t| t > 0.0));
//! ```

mod cast_stage;
mod distance_stage;
mod mailbox;
mod observers;
mod path;
mod record;
mod run;
mod sinks;
mod stages;
mod stats;
mod view;
mod workspace;

pub use cast_stage::TileCaster;
pub use distance_stage::{CpuDistanceStage, ExactDistance, TilesStage, VulkanStage};
pub use observers::{ChannelObserver, JsonLines};
pub use path::{CameraPath, Extent, FixedSource, Key, PathError, PathSource, Units};
pub use record::{FrameRecord, Spans, TileRecord, WorkerShare};
pub use run::{PipelineConfig, PipelineError, RunSummary, Stages, run_pipelined, run_sequential};
pub use sinks::{Capture, NullSink, PngSequence, SinkError, downsample_into, write_png};
pub use stages::{CastStage, DistanceStage, FrameSource, Observer, Sink, StageError};
pub use stats::{FrameStats, Stage, Summary, bound_of, median, percentile};
pub use view::{Changes, Source, View};
pub use workspace::{DistanceDetail, Span, StageTimings, TileBuf, TiledImage, Workspace};
