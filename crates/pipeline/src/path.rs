//! Camera paths (`configs/paths/*.toml`): keyframes interpolated into frames, so that every
//! measurement — `render`, `bench`, `profile`, the viewer's replay — can be repeated.
//!
//! ```toml
//! description = "Low pass over the field, looking ahead and down"
//! units = "extent"   # or "world"
//! frames = 60        # frames the path is cut into, unless the caller says otherwise
//! fov = 45           # degrees, unless a key says otherwise
//!
//! [[key]]
//! t = 0.0            # key time; frames are spread evenly from the first key to the last
//! eye = [0.5, 0.30, 1.10]
//! target = [0.5, 0.0, 0.45]
//!
//! [[key]]
//! t = 1.0
//! eye = [0.55, 0.25, 0.95]
//! target = [0.45, 0.0, 0.35]
//! level = 4                      # scene changes: from this key on
//! effects = ["normals", "sky", "fog"]
//! ```
//!
//! With `units = "extent"`, `x` and `z` are fractions of the field's extent and `y` is the
//! height above the field's lowest point in units of its larger extent, so one path frames
//! every size of a generated terrain alike; `"world"` takes world coordinates. Eye and target
//! follow a Catmull-Rom spline through the keys (tangents from the neighbouring keys, scaled
//! to uneven key spacing), the field of view is interpolated linearly, and `level` and
//! `effects` change in steps at their key.

use std::path::{Path, PathBuf};

use glam::DVec3;
use hc_cast::{Camera, Effect, Effects, EffectsError};
use serde::Deserialize;

use crate::stages::{FrameSource, StageError};
use crate::view::View;

/// How path coordinates map to the world.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// Fractions of the field's extent (see the module docs).
    Extent,
    /// World units.
    World,
}

/// One keyframe.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Key {
    /// Key time (any unit; frames are spread evenly over the keys' span).
    pub t: f64,
    /// Eye position.
    pub eye: [f64; 3],
    /// Point looked at.
    pub target: [f64; 3],
    /// Vertical field of view in degrees (default: the path's).
    pub fov: Option<f64>,
    /// Bounding level from this key on.
    pub level: Option<usize>,
    /// Effects from this key on.
    pub effects: Option<Vec<Effect>>,
}

fn default_frames() -> u32 {
    60
}
fn default_fov() -> f64 {
    45.0
}
fn default_units() -> Units {
    Units::Extent
}

/// A camera path.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraPath {
    /// What the path shows.
    #[serde(default)]
    pub description: String,
    /// Coordinates.
    #[serde(default = "default_units")]
    pub units: Units,
    /// Frames the path is cut into by default.
    #[serde(default = "default_frames")]
    pub frames: u32,
    /// Vertical field of view in degrees where a key does not say.
    #[serde(default = "default_fov")]
    pub fov: f64,
    /// The keys, in increasing time.
    #[serde(rename = "key", default)]
    pub keys: Vec<Key>,
}

/// The field a path is flown over: what `units = "extent"` is relative to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extent {
    /// World extent along x.
    pub x: f64,
    /// World extent along z.
    pub z: f64,
    /// Lowest height.
    pub h_min: f64,
}

impl Extent {
    /// The extent of a field.
    pub fn of(field: &hc_field::HeightField) -> Self {
        let (x, z) = field.extent_xz();
        Extent {
            x,
            z,
            h_min: f64::from(field.height_range().0),
        }
    }
}

/// A camera path that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PathError {
    /// The file cannot be read.
    #[error("{}: cannot read: {cause}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// A problem inside a named file.
    #[error("{}: bad camera path: {cause}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// The problem.
        cause: Box<PathError>,
    },
    /// Not TOML of the path schema.
    #[error("{0}")]
    Syntax(String),
    /// No `[[key]]`.
    #[error("no [[key]]: a path needs at least one key")]
    NoKeys,
    /// `frames = 0`.
    #[error("frames must be at least 1")]
    NoFrames,
    /// A NaN or infinite value in key `0`.
    #[error("key {0}: values must be finite")]
    NotFinite(usize),
    /// Eye and target of a key are one point.
    #[error("key {0}: eye and target are the same point")]
    EyeIsTarget(usize),
    /// A field of view outside (0, 180).
    #[error("key {0}: fov must be between 0 and 180 degrees")]
    Fov(usize),
    /// Key times that do not increase.
    #[error("key {0}: times must increase")]
    TimeOrder(usize),
    /// `level = 0`.
    #[error("key {0}: level must be at least 1")]
    Level(usize),
    /// The spline passes eye and target through one point at a frame.
    #[error("frame {0}: eye and target of the path meet")]
    Meet(u64),
    /// A key's effects that do not go together.
    #[error("key {key}: {cause}")]
    Effects {
        /// The key.
        key: usize,
        /// The problem.
        cause: EffectsError,
    },
}

impl CameraPath {
    /// Reads and checks a path file; errors name the file.
    pub fn load(path: &Path) -> Result<Self, PathError> {
        let text = std::fs::read_to_string(path).map_err(|cause| PathError::Read {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::parse(&text).map_err(|e| PathError::InFile {
            path: path.to_path_buf(),
            cause: Box::new(e),
        })
    }

    /// Parses and checks a path.
    pub fn parse(text: &str) -> Result<Self, PathError> {
        let p: CameraPath =
            toml::from_str(text).map_err(|e| PathError::Syntax(e.message().to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// Checks what a file may get wrong.
    pub fn validate(&self) -> Result<(), PathError> {
        if self.keys.is_empty() {
            return Err(PathError::NoKeys);
        }
        if self.frames == 0 {
            return Err(PathError::NoFrames);
        }
        for (i, k) in self.keys.iter().enumerate() {
            let finite = k.t.is_finite() && k.eye.iter().chain(&k.target).all(|v| v.is_finite());
            if !finite {
                return Err(PathError::NotFinite(i));
            }
            if k.eye == k.target {
                return Err(PathError::EyeIsTarget(i));
            }
            let fov = k.fov.unwrap_or(self.fov);
            if !(fov > 0.0 && fov < 180.0) {
                return Err(PathError::Fov(i));
            }
            if i > 0 && k.t <= self.keys[i - 1].t {
                return Err(PathError::TimeOrder(i));
            }
            if k.level == Some(0) {
                return Err(PathError::Level(i));
            }
            if let Some(list) = &k.effects {
                Effects::from_list(list, 1.0)
                    .map_err(|cause| PathError::Effects { key: i, cause })?;
            }
        }
        Ok(())
    }

    /// The key time of frame `k` of `n` (evenly spread from the first key to the last).
    pub fn time_of(&self, k: u32, n: u32) -> f64 {
        let (t0, t1) = (self.keys[0].t, self.keys[self.keys.len() - 1].t);
        if n <= 1 {
            t0
        } else {
            t0 + (t1 - t0) * f64::from(k) / f64::from(n - 1)
        }
    }

    fn to_world(&self, p: [f64; 3], e: &Extent) -> DVec3 {
        match self.units {
            Units::World => DVec3::from(p),
            Units::Extent => DVec3::new(p[0] * e.x, e.h_min + p[1] * e.x.max(e.z), p[2] * e.z),
        }
    }

    /// Eye, target (world) and field of view (degrees) at key time `t` (clamped to the keys).
    pub fn pose_at(&self, t: f64, e: &Extent) -> (DVec3, DVec3, f64) {
        let k = &self.keys;
        let n = k.len();
        let fov_of = |i: usize| k[i].fov.unwrap_or(self.fov);
        if n == 1 || t <= k[0].t {
            return (
                self.to_world(k[0].eye, e),
                self.to_world(k[0].target, e),
                fov_of(0),
            );
        }
        if t >= k[n - 1].t {
            let l = n - 1;
            return (
                self.to_world(k[l].eye, e),
                self.to_world(k[l].target, e),
                fov_of(l),
            );
        }
        let i = k.windows(2).position(|w| t < w[1].t).unwrap_or(n - 2);
        let (ta, tb) = (k[i].t, k[i + 1].t);
        let u = (t - ta) / (tb - ta);
        let spline = |get: &dyn Fn(usize) -> DVec3| {
            // Catmull-Rom tangents for uneven spacing: the chord over the neighbours' span,
            // one-sided at the ends; cubic Hermite between the two keys.
            let tangent = |j: usize| {
                let (a, b) = (j.saturating_sub(1), (j + 1).min(n - 1));
                (get(b) - get(a)) / (k[b].t - k[a].t)
            };
            let (p0, p1) = (get(i), get(i + 1));
            let (m0, m1) = (tangent(i) * (tb - ta), tangent(i + 1) * (tb - ta));
            let (u2, u3) = (u * u, u * u * u);
            p0 * (2.0 * u3 - 3.0 * u2 + 1.0)
                + m0 * (u3 - 2.0 * u2 + u)
                + p1 * (-2.0 * u3 + 3.0 * u2)
                + m1 * (u3 - u2)
        };
        let eye = spline(&|j| self.to_world(k[j].eye, e));
        let target = spline(&|j| self.to_world(k[j].target, e));
        let fov = fov_of(i) + (fov_of(i + 1) - fov_of(i)) * u;
        (eye, target, fov)
    }

    /// The last key at or before time `t` that sets a value, by `get`.
    fn step<T: Clone>(&self, t: f64, get: impl Fn(&Key) -> Option<T>) -> Option<T> {
        self.keys
            .iter()
            .take_while(|k| k.t <= t)
            .filter_map(get)
            .last()
    }
}

/// Frames along a camera path: the base view (viewport, method, level, effects, surface) with
/// the path's camera and its keys' scene changes.
pub struct PathSource {
    path: CameraPath,
    frames: u32,
    base: View,
    extent: Extent,
    /// Effects of each key that sets them, parsed once.
    key_effects: Vec<Option<Effects>>,
}

impl PathSource {
    /// `frames` frames (default: the path's own count) of `path` over a field of `extent`,
    /// each a copy of `base` with the path's camera; `fog_distance` for keys listing `fog`.
    pub fn new(
        path: CameraPath,
        frames: Option<u32>,
        base: View,
        extent: Extent,
        fog_distance: f32,
    ) -> Result<Self, PathError> {
        path.validate()?;
        let key_effects = path
            .keys
            .iter()
            .enumerate()
            .map(|(i, k)| {
                k.effects
                    .as_ref()
                    .map(|list| {
                        Effects::from_list(list, fog_distance)
                            .map_err(|cause| PathError::Effects { key: i, cause })
                    })
                    .transpose()
            })
            .collect::<Result<_, _>>()?;
        Ok(PathSource {
            frames: frames.unwrap_or(path.frames).max(1),
            path,
            base,
            extent,
            key_effects,
        })
    }

    /// The view of frame `k`.
    pub fn view(&self, k: u32) -> Option<View> {
        let t = self.path.time_of(k, self.frames);
        let (eye, target, fov) = self.path.pose_at(t, &self.extent);
        let (w, h) = (self.base.camera.width, self.base.camera.height);
        let camera = Camera::look_at(eye, target, fov, w, h)?;
        let mut v = View {
            camera,
            ..self.base
        };
        if let Some(l) = self.path.step(t, |k| k.level) {
            v.level = l;
            v.auto = false; // the path fixes the level from this key on
        }
        let effects = self
            .path
            .keys
            .iter()
            .zip(&self.key_effects)
            .take_while(|(k, _)| k.t <= t)
            .filter_map(|(_, e)| *e)
            .last();
        if let Some(e) = effects {
            v.effects = e;
        }
        Some(v)
    }

    /// The number of frames.
    pub fn frames(&self) -> u32 {
        self.frames
    }
}

impl FrameSource for PathSource {
    fn next_view(&mut self, frame: u64) -> Result<Option<View>, StageError> {
        if frame >= u64::from(self.frames) {
            return Ok(None);
        }
        self.view(frame as u32)
            .map(Some)
            .ok_or_else(|| PathError::Meet(frame).into())
    }
}

/// The same view for a number of frames (a fixed camera).
pub struct FixedSource {
    /// The view.
    pub view: View,
    /// How many frames.
    pub frames: u64,
}

impl FrameSource for FixedSource {
    fn next_view(&mut self, frame: u64) -> Result<Option<View>, StageError> {
        Ok((frame < self.frames).then_some(self.view))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::{CameraPath, Extent};

    const PATH: &str = r#"
        units = "world"
        frames = 5
        [[key]]
        t = 0
        eye = [0, 10, 0]
        target = [0, 0, 10]
        [[key]]
        t = 1
        eye = [10, 10, 0]
        target = [10, 0, 10]
        fov = 60
        level = 3
        [[key]]
        t = 3
        eye = [10, 20, 20]
        target = [10, 0, 30]
    "#;

    #[test]
    fn passes_through_its_keys_and_steps_scene_changes() {
        let p = CameraPath::parse(PATH).unwrap();
        let e = Extent {
            x: 1.0,
            z: 1.0,
            h_min: 0.0,
        };
        for k in &p.keys {
            let (eye, target, _) = p.pose_at(k.t, &e);
            assert!((eye - glam::DVec3::from(k.eye)).length() < 1e-12);
            assert!((target - glam::DVec3::from(k.target)).length() < 1e-12);
        }
        let (_, _, fov) = p.pose_at(0.5, &e);
        assert!((fov - 52.5).abs() < 1e-12);
        assert_eq!(p.step(0.5, |k| k.level), None);
        assert_eq!(p.step(2.0, |k| k.level), Some(3));
        assert_eq!(p.time_of(0, 5), 0.0);
        assert_eq!(p.time_of(4, 5), 3.0);
        // Smooth: no jump between frames spaced finely.
        let mut last = p.pose_at(0.0, &e).0;
        for i in 1..=300 {
            let now = p.pose_at(f64::from(i) * 0.01, &e).0;
            assert!((now - last).length() < 0.5, "jump at {i}");
            last = now;
        }
    }

    #[test]
    fn bad_paths_are_refused_with_a_reason() {
        for (text, why) in [
            ("frames = 3", "key"),
            (
                "[[key]]\nt = 0\neye = [0,0,0]\ntarget = [0,0,0]",
                "same point",
            ),
            (
                "[[key]]\nt = 1\neye = [0,1,0]\ntarget = [0,0,1]\n[[key]]\nt = 1\neye = [0,1,0]\ntarget = [0,0,1]",
                "increase",
            ),
            (
                "[[key]]\nt = 0\neye = [0,1,0]\ntarget = [0,0,1]\nfov = 200",
                "fov",
            ),
            (
                "[[key]]\nt = 0\neye = [0,1,0]\ntarget = [0,0,1]\nroll = 3",
                "roll",
            ),
        ] {
            let e = CameraPath::parse(text).unwrap_err().to_string();
            assert!(e.contains(why), "{text}: {e}");
        }
    }
}
