//! Frames whose eye is below the ground. Every ray of such a frame starts inside the terrain
//! and hits at once, so the picture is one colour: nothing fails, and without a word a user
//! takes it for a render (issue 17: a pack prepared without `gen`'s `--cell 10 --z-scale 0.1`
//! has mountains a hundred times too steep, and the flyover path runs inside them).

use std::fmt::Write as _;

use hc_cast::Camera;
use hc_field::HeightField;
use hc_pipeline::{FrameStats, Observer, StageError};

/// Runs of frames kept (the count of frames below goes on past them).
const MAX_RUNS: usize = 64;

/// One frame with the eye below the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Below {
    /// Frame number.
    pub frame: u64,
    /// The eye's height.
    pub eye: f64,
    /// The ground's height under it (the caster's bilinear surface).
    pub ground: f64,
}

/// What a run's frames showed of the eye against the ground ([`crate::Session::underground`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Underground {
    /// Frames checked.
    pub frames: u64,
    /// Runs of consecutive frames with the eye below the ground, `(first, last)`: the first 64.
    pub runs: Vec<(u64, u64)>,
    /// Frames below, in all.
    pub below: u64,
    /// The first frame below.
    pub first: Option<Below>,
}

impl Underground {
    /// Checks `camera` of frame `frame` against `field`. Outside the field's footprint there
    /// is no ground to be under.
    pub fn check(&mut self, frame: u64, camera: &Camera, field: &HeightField) {
        self.frames += 1;
        let e = camera.eye;
        let Some(ground) = field.height_at(e.x, e.z) else {
            return;
        };
        if e.y >= ground {
            return;
        }
        self.below += 1;
        self.first.get_or_insert(Below {
            frame,
            eye: e.y,
            ground,
        });
        let kept = self.runs.len();
        match self.runs.last_mut() {
            Some((_, last)) if *last + 1 == frame => *last = frame,
            // Bounded for a viewer's hours-long run; the notice names the first few anyway.
            _ if kept < MAX_RUNS => self.runs.push((frame, frame)),
            _ => {}
        }
    }

    /// One line for the user when some frame had the eye below the ground: which frames, the
    /// eye against the ground at the first, and what to check. `None` when none did.
    pub fn notice(&self) -> Option<String> {
        let b = self.first?;
        let mut frames = String::new();
        for (i, &(a, z)) in self.runs.iter().enumerate() {
            if i == 4 {
                let _ = write!(frames, ", ...");
                break;
            }
            let sep = if i > 0 { ", " } else { "" };
            let _ = if a == z {
                write!(frames, "{sep}{a}")
            } else {
                write!(frames, "{sep}{a}-{z}")
            };
        }
        Some(format!(
            "the eye is below the ground in {} of {} frames ({frames}): at frame {} it is at height {:.1}, the ground under it at {:.1}, so every ray starts inside the terrain and the frame is one colour; raise the camera, or check the pack's scale with `heightcast info` (a 16-bit PNG from `heightcast gen` holds decimetres 10 m apart: prep it with --cell 10 --z-scale 0.1)",
            self.below, self.frames, b.frame, b.eye, b.ground
        ))
    }
}

/// The observer that fills an [`Underground`] as frames finish.
pub(crate) struct GroundWatch<'a> {
    pub field: &'a HeightField,
    pub log: &'a mut Underground,
}

impl Observer for GroundWatch<'_> {
    fn frame(&mut self, stats: &FrameStats<'_>) -> Result<(), StageError> {
        self.log.check(stats.frame, &stats.view.camera, self.field);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use hc_field::{Grid, Quant};

    #[test]
    fn frames_below_the_ground_are_named_in_runs() {
        // A ramp: height = 2 * x over a 5 x 5 field with cells of 1.
        let h: Vec<f32> = (0..25).map(|i| 2.0 * (i % 5) as f32).collect();
        let field = HeightField::new(Grid::from_row_major_vec(5, 5, h, Quant::IDENTITY, 0), 1.0);
        let cam = |x: f64, y: f64| Camera {
            eye: DVec3::new(x, y, 2.0),
            yaw: 0.0,
            pitch: 0.0,
            fov_y: 1.0,
            width: 8,
            height: 8,
        };
        let mut u = Underground::default();
        // Above, below (x 1.5: ground 3.0), below, above, outside the field, below.
        for (f, (x, y)) in [
            (0.5, 5.0),
            (1.5, 2.9),
            (2.0, 3.9),
            (2.0, 4.0),
            (-1.0, -9.0),
            (3.0, 0.0),
        ]
        .into_iter()
        .enumerate()
        {
            u.check(f as u64, &cam(x, y), &field);
        }
        assert_eq!((u.frames, u.below), (6, 3));
        assert_eq!(u.runs, vec![(1, 2), (5, 5)]);
        let b = u.first.unwrap();
        assert_eq!((b.frame, b.eye), (1, 2.9));
        assert!((b.ground - 3.0).abs() < 1e-12);
        let n = u.notice().unwrap();
        assert!(
            n.contains("3 of 6 frames (1-2, 5)") && n.contains("height 2.9"),
            "{n}"
        );
        assert_eq!(Underground::default().notice(), None);
        // Below every other frame for a long run: the runs kept are bounded, the count is not.
        let mut long = Underground::default();
        for f in 0..1000u64 {
            long.check(f, &cam(1.5, if f % 2 == 0 { 0.0 } else { 9.0 }), &field);
        }
        assert_eq!((long.below, long.runs.len()), (500, MAX_RUNS));
        assert!(long.notice().unwrap().contains("(0, 2, 4, 6, ...)"));
    }
}
