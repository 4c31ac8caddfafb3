//! `view --record PATH.toml`: the flown camera written as a camera path
//! (`configs/paths` format, world units, one key a displayed frame at `t` = its frame number),
//! so that `view --path` and `render --path` replay it frame for frame. A key sits exactly on
//! its frame (the path's spline passes through its keys, and frame `k` of `n` falls on `t = k`),
//! with the level and effects from the frame they changed on. The method is not part of a
//! path: replay with the same `--method`.

use std::fmt::Write as _;
use std::path::Path;

use hc_cast::Effects;
use hc_pipeline::{FrameStats, Observer, StageError};

/// One displayed frame's pose and scene switches.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pose {
    eye: glam::DVec3,
    forward: glam::DVec3,
    fov_deg: f64,
    level: usize,
    effects: Effects,
}

/// Keeps every displayed frame's camera.
#[derive(Default)]
pub struct PathRecorder {
    poses: Vec<Pose>,
}

impl PathRecorder {
    /// Frames recorded.
    pub fn frames(&self) -> usize {
        self.poses.len()
    }

    /// The path as TOML text.
    pub fn to_toml(&self) -> String {
        let mut s = format!(
            "description = \"Recorded by heightcast view ({} frames)\"\nunits = \"world\"\nframes = {}\n",
            self.poses.len(),
            self.poses.len().max(1)
        );
        let mut prev: Option<&Pose> = None;
        for (k, p) in self.poses.iter().enumerate() {
            // The target one unit along the view: look_at gives the view's direction back to
            // the last bits of f64.
            let t = p.eye + p.forward;
            let _ = write!(
                s,
                "\n[[key]]\nt = {k}\neye = [{:?}, {:?}, {:?}]\ntarget = [{:?}, {:?}, {:?}]\nfov = {:?}\n",
                p.eye.x, p.eye.y, p.eye.z, t.x, t.y, t.z, p.fov_deg
            );
            if prev.is_none_or(|q| q.level != p.level) {
                let _ = writeln!(s, "level = {}", p.level);
            }
            if prev.is_none_or(|q| q.effects != p.effects) {
                let names: Vec<String> = p
                    .effects
                    .list()
                    .map(|e| format!("\"{}\"", e.name()))
                    .collect();
                let _ = writeln!(s, "effects = [{}]", names.join(", "));
            }
            prev = Some(p);
        }
        s
    }

    /// Writes the path to `path` (atomically).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let text = self.to_toml();
        hc_field::write_atomically(path, |f| std::io::Write::write_all(f, text.as_bytes()))
    }
}

impl Observer for PathRecorder {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        let c = &st.view.camera;
        let (forward, _, _) = c.basis();
        self.poses.push(Pose {
            eye: c.eye,
            forward,
            fov_deg: c.fov_y.to_degrees(),
            level: st.view.level,
            effects: st.view.effects,
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use hc_pipeline::{CameraPath, Extent};

    #[test]
    fn a_recorded_path_replays_its_poses() {
        let mut r = PathRecorder::default();
        for k in 0..5 {
            let yaw = 0.3 * f64::from(k);
            let c = hc_cast::Camera {
                eye: glam::DVec3::new(10.0 * f64::from(k), 50.0, 3.0),
                yaw,
                pitch: -0.2,
                fov_y: 0.8,
                width: 8,
                height: 6,
            };
            let (forward, _, _) = c.basis();
            r.poses.push(Pose {
                eye: c.eye,
                forward,
                fov_deg: c.fov_y.to_degrees(),
                level: 1 + (k as usize) / 3,
                effects: Effects::BASIC,
            });
        }
        let p = CameraPath::parse(&r.to_toml()).unwrap();
        assert_eq!(p.frames, 5);
        let e = Extent {
            x: 1.0,
            z: 1.0,
            h_min: 0.0,
        };
        for (k, pose) in r.poses.iter().enumerate() {
            let (eye, target, fov) = p.pose_at(p.time_of(k as u32, 5), &e);
            assert_eq!(eye, pose.eye);
            let cam = hc_cast::Camera::look_at(eye, target, fov, 8, 6).unwrap();
            assert!((cam.basis().0 - pose.forward).length() < 1e-12);
            assert!((cam.fov_y - 0.8).abs() < 1e-12);
        }
        assert!(p.keys[3].level == Some(2) && p.keys[1].level.is_none());
    }
}
