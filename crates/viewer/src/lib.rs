//! The interactive viewer (paper sections 4 and 6.5): [`run`] opens a window (winit) whose
//! frames come through the pipeline, shown by a swapchain on the distance stage's own Vulkan
//! device; the camera has no roll ([`Controller`]: fly and orbit modes, terrain following, a
//! floor, speeds scaled to the field, frame-rate independent motion); keys ([`Key`]) switch
//! method, level and effects live; F12 writes screenshots; [`Script`] plays timed input.
//!
//! ```
//! use hc_viewer::{Controller, Ground, Move};
//!
//! struct Flat;
//! impl Ground for Flat {
//!     fn height_at(&self, _x: f64, _z: f64) -> Option<f64> { Some(0.0) }
//! }
//! let cam = hc_cast::Camera::look_at(
//!     glam::DVec3::new(0.0, 50.0, 0.0), glam::DVec3::new(0.0, 0.0, 100.0), 45.0, 800, 600,
//! ).unwrap();
//! let mut c = Controller::new(&cam, 1000.0, 1.0);
//! c.key(Move::Forward, true);
//! assert!(c.update(0.5, &Flat));
//! assert!(c.camera(800, 600).eye.z > 0.0);
//! ```

mod app;
mod controller;
mod input;
mod live;
mod overlay;
mod record;
mod script;
mod socket;

pub use app::{ViewerError, ViewerOptions, ViewerReport, run};
pub use controller::{Controller, Ground, Mode, Move};
pub use input::Key;
pub use live::{EFFECT_KEYS, LevelChoice, LiveStats};
pub use overlay::{FontError, TextPainter, system_font};
pub use record::PathRecorder;
pub use script::{Event, Script, ScriptError};
pub use socket::{LineCast, SocketError, StatsSocket, command};

/// Every key the viewer knows, one line each (F1 prints it).
pub fn help() -> String {
    let mut s = String::from(
        "keys:\n  W/S forward/back, A/D left/right, E or Space up, Q or Ctrl down, Shift fast, scroll: speed\n  mouse button held + move: look; O: orbit the point under the cursor (again: fly); T: terrain following\n  1..7 method (naive, coherence, quadtree, raster, hybrid, oracle, reference)\n  + finer bounding level, - coarser, L automatic\n",
    );
    for (k, e) in EFFECT_KEYS {
        s.push_str(&format!("  F{k} effect {}\n", e.name()));
    }
    s.push_str("  P next render profile, X supersampling 1x1/2x2/3x3\n");
    s.push_str("  G GPU module two-pass/single-pass, C distance source GPU module/cpu\n");
    s.push_str("  Tab statistics overlay, F1 this help, F12 screenshot (PNG and its camera)\n");
    s.push_str("  Home the scene's camera, Escape quit");
    s
}
