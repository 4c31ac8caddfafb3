//! One place that builds a render session for every command (`render`, `bench`, `view`,
//! `profile`): a typed [`RenderConfig`] (from [`SessionArgs`], a scene file or code), and the
//! [`Session`] that owns the caster, the distance stages (the GPU module, the `cpu` source,
//! `oracle`'s exact source) and runs the pipeline over them.
//!
//! ```
//! use hc_field::{Grid, HeightField, Pack, Quant};
//! use hc_pipeline::Capture;
//! use hc_session::{DistanceChoice, GpuAccess, Recorder, RenderConfig, RunMode, Session};
//!
//! // A small generated field, prepared into a pack.
//! let dir = tempfile::tempdir().unwrap();
//! let t = hc_gen::generate(hc_gen::Kind::Fbm, 65, 65, 7);
//! let quant = Quant { scale: hc_gen::Z_SCALE as f32, offset: 0.0 };
//! let field = HeightField::new(Grid::from_row_major_u16(65, 65, &t.decimetres, quant, 4), 10.0);
//! let path = dir.path().join("t.hcf");
//! hc_prep::build_and_write(&field, None, &hc_prep::Bake::default(), "doc".into(), &path, false).unwrap();
//!
//! let pack = Pack::open(&path).unwrap();
//! let mut cfg = RenderConfig::new(&path);
//! cfg.method = hc_cast::Method::Raster;
//! cfg.size = (64, 48);
//! cfg.distance = DistanceChoice::Cpu;
//! let mut session = Session::new(&cfg, &pack, GpuAccess::Open).unwrap();
//! let (mut source, mut sink, mut rec) = (session.fixed_source(3), Capture::default(), Recorder::default());
//! let summary = session
//!     .run(&mut source, &mut sink, &mut [&mut rec], RunMode::Pipelined { workspaces: 3 })
//!     .unwrap();
//! assert_eq!((summary.frames, sink.frame), (3, Some(2)));
//! assert!(rec.hits > 0 && session.distance_name(cfg.method) == "cpu");
//! ```

mod args;
mod auto;
mod auto_source;
mod config;
mod error;
mod ground;
mod live;
mod prefetch;
mod scene;
mod session;

pub use args::{
    DistanceArg, LevelArg, Pass2Arg, SessionArgs, SurfaceArg, VariantArg, parse_level, parse_size,
    parse_vec3,
};
pub use auto::{AutoLevel, Rung};
pub use auto_source::AutoChoice;
pub use config::{CameraSpec, DepthChoice, DistanceChoice, GpuChoice, RenderConfig, load_profile};
pub use error::SessionError;
pub use ground::{Below, Underground};
pub use live::{LevelCommand, LiveCommand, LiveCommandError, LiveTarget, Switch, level_step};
pub use scene::{SceneCamera, SceneFile};
pub use session::{
    DistanceSwitch, GpuAccess, Recorder, Resolved, RunMode, Session, SessionDistance,
    chunk_step_for, variant_name,
};
