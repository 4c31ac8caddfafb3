//! The interactive viewer (paper sections 4 and 6.5), in progress: the camera without roll
//! ([`Controller`]: fly and orbit modes, terrain following, a floor, speeds scaled to the
//! field, frame-rate independent motion), the keys it knows ([`Key`]) and scripted input
//! ([`Script`]). The window, the swapchain on the distance stage's device and the live
//! switches come next (issue 11).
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

mod controller;
mod input;
mod script;

pub use controller::{Controller, Ground, Mode, Move};
pub use input::Key;
pub use script::{Event, Script, ScriptError};
