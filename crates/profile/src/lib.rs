//! The terminal profiler (`heightcast profile`): is the GPU module or the CPU caster the
//! bottleneck, which tiles cost most, and what to change.
//!
//! One statistics model ([`Model`]) over one stream of [`hc_pipeline::FrameRecord`]s, whatever
//! makes them: the profiler's own pipeline flying a camera path ([`own`]), a viewer attached
//! through its `--stats-socket` ([`Attach`]), or a `--stats-jsonl` file replayed ([`replay`]).
//! The [`Verdict`] names the stage that bounds the frame rate in plain words; the [`Sweep`]
//! measures bounding levels and thread counts and names the best; [`App`] shows it all in
//! ratatui panes, [`headless::run`] writes it as JSON.
//!
//! ```
//! use hc_profile::{Model, Verdict};
//! use hc_pipeline::{FrameRecord, Stage};
//!
//! // Frames as `render --stats-jsonl` writes them: a distance stage of 30 ms beside a cast
//! // stage of 80 ms.
//! let line = r#"{"frame":5,"pipelined":true,"method":"raster","level":4,"size":[64,48],
//!   "changes":[],"distance_source":"cpu","distance_ms":30.0,"cast_ms":80.0,"display_ms":0.5,
//!   "cast_idle_ms":0.0,"gpu_thread_idle_ms":49.5,"interval_ms":80.0,"latency_ms":190.0,
//!   "bound":"cast","rays":3072,"hits":3000,"cells":60000,"tests":60000,"steals":0,
//!   "utilisation":0.97,"workers":[],"tiles":[]}"#;
//! let mut model = Model::new();
//! for k in 0..4 {
//!     let mut f = FrameRecord::parse(&line.replace('\n', "")).unwrap();
//!     f.frame = 5 + k;
//!     model.push(f);
//! }
//! let v = Verdict::of(&model.window(), Some(8)).unwrap();
//! assert_eq!(v.bound, Stage::Cast);
//! assert!(v.advice.contains("a finer bounding level (3)"));
//! ```

mod app;
mod capture;
mod feed;
pub mod headless;
mod model;
pub mod own;
mod panes;
mod sweep;
#[cfg(test)]
mod synthetic;
mod verdict;

pub use app::{App, AppOptions, MIN_SIZE, Mode, Right};
pub use capture::{Capture, CaptureError, DEFAULT_DIR, Delta, compare};
pub use feed::{Attach, Command, Control, ControlError, Event, FeedError, Replay, replay};
pub use model::{Config, HISTORY, Model, Series, Stat, WINDOW};
pub use sweep::{Sweep, SweepRow};
pub use verdict::Verdict;
